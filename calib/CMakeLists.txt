# seamtrack::calib: Ceres hand-eye calibration of T_N_S, camera intrinsics,
# laser plane, time-delay estimation. Sources are globbed.
file(GLOB calib_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
seamtrack_add_library(calib
  SOURCES ${calib_sources}
  PUBLIC_DEPS seamtrack::core seamtrack::vision seamtrack::robot
  PRIVATE_DEPS seamtrack::sim Ceres::ceres opencv_calib3d)
