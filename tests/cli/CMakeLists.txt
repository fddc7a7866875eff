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
add_dependencies(cli_tests seamtrack seamtrackd)

# The bad-input sweep over every entry point of seamtrack and seamtrackd
# (bad_input_sweep.sh says what each case must do).
add_test(NAME cli_bad_input_sweep
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/bad_input_sweep.sh $<TARGET_FILE:seamtrack>
          $<TARGET_FILE:seamtrackd> ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_bad_input_sweep PROPERTIES LABELS cli TIMEOUT 1800)

# Every ```sh block of the READMEs, run as written in a scratch folder
# (docs_commands.sh says how blocks that cannot run here are marked).
add_test(NAME cli_docs_commands
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/docs_commands.sh $<TARGET_FILE:seamtrack>
          $<TARGET_FILE:seamtrackd> ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_docs_commands PROPERTIES LABELS cli TIMEOUT 1800)
