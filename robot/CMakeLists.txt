# seamtrack::robot: the robot-controller side (kinematics, joint history,
# synchronisation, sensor client, trajectory-based control, robot simulator).
# Sources are globbed: every src/*.cpp belongs to it.
file(GLOB robot_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
seamtrack_add_library(robot
  SOURCES ${robot_sources}
  PUBLIC_DEPS seamtrack::core seamtrack::net nlohmann_json::nlohmann_json Threads::Threads
  # OpenCV drawing for the procedures' PNG plots (trajectory_plot.cpp).
  PRIVATE_DEPS opencv_core opencv_imgproc opencv_imgcodecs)
target_compile_definitions(seamtrack_robot PRIVATE
  SEAMTRACK_ROBOT_MODELS_DIR="${CMAKE_CURRENT_SOURCE_DIR}/models")
