# e2e_tests: the whole system as a user runs it, `seamtrack demo --udp
# --procedure NAME` with seamtrackd as a separate process over loopback UDP
# (label e2e). Needs the seamtrack and seamtrackd executables of this build.
file(GLOB e2e_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
seamtrack_add_test(e2e_tests
  LABELS e2e
  SOURCES ${e2e_test_sources}
  DEPS nlohmann_json::nlohmann_json
  TIMEOUT 240)
add_dependencies(e2e_tests seamtrack seamtrackd)
