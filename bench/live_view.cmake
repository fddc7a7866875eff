# live_view_latency: RESULT -> live view (status and a page's update round)
# as percentiles, the daemon in-process with its live view on loopback.
seamtrack_add_executable(live_view_latency
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/live_view_latency.cpp
  DEPS seamtrack::firmware seamtrack::net CLI11::CLI11 PkgConfig::CPP_HTTPLIB)
target_compile_definitions(live_view_latency PRIVATE SEAMTRACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
