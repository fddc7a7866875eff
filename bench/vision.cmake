# vision_bench: the speed figures in one run (pipeline per method and ROI on
# one frame, the naive OpenCV and Sobel edge-pair baselines, the memory floor,
# and 108 distinct rendered frames cycling as a camera delivers them);
# bench/run-vision.sh runs it on one core and prints the tables.
seamtrack_add_executable(vision_bench
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/vision_bench.cpp ${PROJECT_SOURCE_DIR}/tests/vision/synthetic.cpp
  DEPS seamtrack::vision seamtrack::sim opencv_calib3d opencv_imgproc benchmark::benchmark)
target_include_directories(vision_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests/vision)
target_compile_definitions(vision_bench PRIVATE SEAMTRACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# vision_stripe_digest: per-configuration digests of the stripe extractor's
# output bits, to show that a speed change computes the same (run the builds
# before and after on the same images and compare).
seamtrack_add_executable(vision_stripe_digest
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/vision_stripe_digest.cpp
  DEPS seamtrack::vision opencv_imgcodecs)

# vision_stages: the stages after the stripe extractor (profile, segmentation,
# seam features) each timed on vision_bench's cycling frames; --digest FILE
# writes their results bit for bit, to show that a speed change computes the
# same (compare the files of the builds before and after).
seamtrack_add_executable(vision_stages
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/vision_stages.cpp ${PROJECT_SOURCE_DIR}/tests/vision/synthetic.cpp
  DEPS seamtrack::vision seamtrack::sim)
target_include_directories(vision_stages PRIVATE ${PROJECT_SOURCE_DIR}/tests/vision)
target_compile_definitions(vision_stages PRIVATE SEAMTRACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
