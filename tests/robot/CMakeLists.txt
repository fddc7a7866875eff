# robot_tests: kinematics, joint history, synchronisation, simulator, sensor
# client, delay estimation (label robot). Every *_test.cpp here belongs to it.
file(GLOB robot_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
seamtrack_add_test(robot_tests
  LABELS robot
  SOURCES ${robot_test_sources}
  DEPS seamtrack::robot seamtrack::firmware seamtrack::sim seamtrack::cli_demo)
