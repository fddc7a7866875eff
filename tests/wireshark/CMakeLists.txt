# The Wireshark dissector (net/wireshark/seamtrack.lua) dissecting captures
# with tshark: one written from net's encoder, one of a real exchange with
# seamtrackd on loopback. Without tshark the tests skip, except in CI
# (CI=true), where they fail.
seamtrack_add_test(wireshark_tests
  LABELS wireshark
  SOURCES tshark_support.cpp capture_check.cpp encoder_test.cpp daemon_test.cpp
          mutation_test.cpp
  DEPS seamtrack::net nlohmann_json::nlohmann_json)
add_dependencies(wireshark_tests seamtrackd)
# As in tests/firmware: a cross build starts the daemon through the emulator.
if(CMAKE_CROSSCOMPILING AND CMAKE_CROSSCOMPILING_EMULATOR)
  list(JOIN CMAKE_CROSSCOMPILING_EMULATOR "\" \"" emulator_words)
  file(GENERATE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/seamtrackd-emulated
       CONTENT "#!/bin/sh\nexec \"${emulator_words}\" \"$<TARGET_FILE:seamtrackd>\" \"$@\"\n"
       FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
  set(seamtrackd_for_tests ${CMAKE_CURRENT_BINARY_DIR}/seamtrackd-emulated)
else()
  set(seamtrackd_for_tests $<TARGET_FILE:seamtrackd>)
endif()
target_compile_definitions(wireshark_tests PRIVATE SEAMTRACKD_PATH="${seamtrackd_for_tests}")
