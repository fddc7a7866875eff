# seamtrack::sim: the synthetic world (sim/README.md): workpieces, the stripe
# renderer with its artefacts and scenario files, exact ground truth and its
# JSON file. Used by the tests, the benchmarks, `seamtrack render`, the demo
# and the sim camera; seamtrack::vision does not depend on it. No threads,
# sockets or clocks. Sources are globbed: every src/*.cpp belongs to it.
file(GLOB sim_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
seamtrack_add_library(sim
  SOURCES ${sim_sources}
  PUBLIC_DEPS seamtrack::core opencv_core
  PRIVATE_DEPS opencv_imgcodecs nlohmann_json::nlohmann_json)
