# seamtrack::vision: the pure image pipeline (stripe extraction,
# triangulation, seam features) and the synthetic stripe renderer. No threads,
# sockets or clocks. Sources are globbed: every src/*.cpp belongs to it.
file(GLOB vision_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
seamtrack_add_library(vision
  SOURCES ${vision_sources}
  PUBLIC_DEPS seamtrack::core opencv_core opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json
  PRIVATE_DEPS opencv_calib3d)
