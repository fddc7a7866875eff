# calib_accuracy: the hand-eye accuracy against its Cramer-Rao bound over
# seeded trials (`calib_accuracy --trials 100`, `--plan`), and the committed
# intrinsics / laser-plane sets against their truth (`--sets`); a runner, not
# a timing benchmark.
if(NOT SEAMTRACK_SENSOR_ONLY)
  seamtrack_add_executable(calib_accuracy
    SOURCES ${CMAKE_CURRENT_LIST_DIR}/calib_accuracy.cpp
    DEPS seamtrack::calib CLI11::CLI11 opencv_imgcodecs)
  target_compile_definitions(calib_accuracy PRIVATE SEAMTRACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
