# calib_tests: every tests/calib/*_test.cpp (the robot engineer's delay_test.cpp
# joins by being there). Cost functors are internal to calib/src and included
# from there for the gradient checks.
file(GLOB calib_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
seamtrack_add_test(calib_tests
  LABELS calib
  SOURCES ${calib_test_sources}
  DEPS seamtrack::calib Ceres::ceres opencv_calib3d
  TIMEOUT 120)
target_include_directories(calib_tests PRIVATE ${PROJECT_SOURCE_DIR}/calib/src)
