# cli_tests: the `seamtrack` tool as a user runs it (label cli): `seamtrack
# process` on the committed testdata plus bad files and bad options;
# `seamtrack render`'s default sensor. Needs the seamtrack executable of this
# build.
file(GLOB cli_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
seamtrack_add_test(cli_tests
  LABELS cli
  SOURCES ${cli_test_sources}
  DEPS nlohmann_json::nlohmann_json
  TIMEOUT 120)
add_dependencies(cli_tests seamtrack)
