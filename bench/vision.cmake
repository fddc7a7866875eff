# vision_bench: issue 4's speed figures in one run (pipeline per method and
# ROI, the naive OpenCV baseline, the memory floor); bench/run-vision.sh
# runs it on one core and prints the table.
seamtrack_add_executable(vision_bench
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/vision_bench.cpp ${PROJECT_SOURCE_DIR}/tests/vision/synthetic.cpp
  DEPS seamtrack::vision opencv_calib3d opencv_imgproc benchmark::benchmark)
target_include_directories(vision_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests/vision)
target_compile_definitions(vision_bench PRIVATE SEAMTRACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
