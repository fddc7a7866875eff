# trajectory_tests: Motion Location Buffer, Setpoint Generator, Seam Location
# Buffer and the four procedures in closed-loop simulation (label trajectory).
# Every *_test.cpp here belongs to it; sim_*.cpp are the in-process
# simulation pieces (robot dynamics, geometric sensor) shared with
# trajectory_sim, the tool that prints the procedures' figures and writes PNGs.
file(GLOB trajectory_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
file(GLOB trajectory_sim_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/sim_*.cpp)
set(trajectory_test_deps seamtrack::robot)
if(trajectory_sim_sources)
  add_library(trajectory_sim_support STATIC ${trajectory_sim_sources})
  target_include_directories(trajectory_sim_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(trajectory_sim_support PUBLIC seamtrack::robot)
  target_compile_definitions(trajectory_sim_support PRIVATE SEAMTRACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  seamtrack_target_defaults(trajectory_sim_support)
  list(APPEND trajectory_test_deps trajectory_sim_support)
  seamtrack_add_executable(trajectory_sim
    SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/trajectory_sim_main.cpp
    DEPS seamtrack::robot trajectory_sim_support CLI11::CLI11)
endif()
seamtrack_add_test(trajectory_tests
  LABELS trajectory
  SOURCES ${trajectory_test_sources}
  DEPS ${trajectory_test_deps}
  TIMEOUT 600)
