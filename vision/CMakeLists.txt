# seamtrack::vision: the pure image pipeline (stripe extraction,
# triangulation, seam features), what the sensor's hot path links. It depends
# on nothing of the synthetic world (seamtrack::sim). No threads, sockets or
# clocks. Sources are globbed: every src/*.cpp belongs to it.
file(GLOB vision_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
seamtrack_add_library(vision
  SOURCES ${vision_sources}
  PUBLIC_DEPS seamtrack::core opencv_core)
