seamtrack_add_test(firmware_tests
  LABELS firmware
  SOURCES test_support.cpp daemon_test.cpp config_test.cpp camera_test.cpp probe_test.cpp
          tracking_test.cpp tracking_hard_test.cpp shared_table_test.cpp
  DEPS seamtrack::firmware seamtrack::net seamtrack::vision seamtrack::sim
  TIMEOUT 600)
add_dependencies(firmware_tests seamtrackd)
# In a cross build ctest runs the tests through CMAKE_CROSSCOMPILING_EMULATOR,
# but a daemon they exec() would not run (qemu-user without binfmt): the tests
# then start it through a wrapper that calls the emulator (toolchain/README.md).
if(CMAKE_CROSSCOMPILING AND CMAKE_CROSSCOMPILING_EMULATOR)
  list(JOIN CMAKE_CROSSCOMPILING_EMULATOR "\" \"" emulator_words)
  file(GENERATE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/seamtrackd-emulated
       CONTENT "#!/bin/sh\nexec \"${emulator_words}\" \"$<TARGET_FILE:seamtrackd>\" \"$@\"\n"
       FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
  set(seamtrackd_for_tests ${CMAKE_CURRENT_BINARY_DIR}/seamtrackd-emulated)
else()
  set(seamtrackd_for_tests $<TARGET_FILE:seamtrackd>)
endif()
target_compile_definitions(firmware_tests PRIVATE SEAMTRACKD_PATH="${seamtrackd_for_tests}")

seamtrack_add_test(firmware_netns_tests
  LABELS firmware netns
  SOURCES test_support.cpp netns_test.cpp
  DEPS seamtrack::firmware seamtrack::net seamtrack::vision)

if(SEAMTRACK_WITH_ARAVIS)
  # The GigE Vision fake camera listens on the fixed GVCP port 3956. Two fakes
  # at once both start, and control requests reach the wrong one (ctest -j2
  # failed a GigE test with a read_register timeout on every run, -j1 on
  # none): the Aravis tests never run side by side.
  seamtrack_add_test(firmware_aravis_tests
    LABELS firmware aravis
    RESOURCE_LOCK gvcp_port_3956
    SOURCES test_support.cpp aravis_test.cpp
    DEPS seamtrack::firmware seamtrack::net seamtrack::vision PkgConfig::ARAVIS)
endif()

# The live view's snapshot hand-off (firmware/include/seamtrack/firmware/snapshot.hpp),
# and the same tests under ThreadSanitizer (not in a sanitized build: ASan and
# TSan do not combine).
seamtrack_add_test(snapshot_tests
  LABELS firmware liveview
  SOURCES snapshot_test.cpp
  DEPS seamtrack::core seamtrack::net)
target_include_directories(snapshot_tests PRIVATE ${PROJECT_SOURCE_DIR}/firmware/include)
if(NOT SEAMTRACK_SANITIZE)
  seamtrack_add_test(snapshot_tsan_tests
    LABELS firmware liveview no_asan
    SOURCES snapshot_test.cpp
    DEPS seamtrack::core seamtrack::net)
  target_include_directories(snapshot_tsan_tests PRIVATE ${PROJECT_SOURCE_DIR}/firmware/include)
  target_compile_options(snapshot_tsan_tests PRIVATE -fsanitize=thread -fno-omit-frame-pointer)
  target_link_options(snapshot_tsan_tests PRIVATE -fsanitize=thread)
endif()

# The live view end to end: seamtrackd with the sim camera and HTTP on
# loopback, its endpoints, and the page in headless Chromium.
seamtrack_add_test(live_view_tests
  LABELS firmware liveview
  SOURCES test_support.cpp live_view_test.cpp
  DEPS seamtrack::firmware seamtrack::net seamtrack::vision PkgConfig::CPP_HTTPLIB
  TIMEOUT 300)
add_dependencies(live_view_tests seamtrackd)
target_compile_definitions(live_view_tests PRIVATE SEAMTRACKD_PATH="${seamtrackd_for_tests}")

# The recorder: its ring and dump files, a dump replayed through the replay
# camera and `seamtrack process`, no allocation on the vision thread (this
# executable replaces operator new, as ASan does: label no_asan).
seamtrack_add_test(recorder_tests
  LABELS firmware liveview no_asan
  SOURCES test_support.cpp recorder_test.cpp
  DEPS seamtrack::firmware seamtrack::net seamtrack::vision opencv_imgcodecs
  TIMEOUT 300)
add_dependencies(recorder_tests seamtrack seamtrackd)
target_compile_definitions(recorder_tests PRIVATE SEAMTRACK_CLI_PATH="$<TARGET_FILE:seamtrack>"
  SEAMTRACKD_PATH="${seamtrackd_for_tests}")

# The recorder's slot hand-off under contention, and the same with
# recorder.cpp compiled under ThreadSanitizer (not in a sanitized build).
seamtrack_add_test(recorder_race_tests
  LABELS firmware liveview
  SOURCES recorder_race_test.cpp
  DEPS seamtrack::firmware opencv_imgcodecs)
if(NOT SEAMTRACK_SANITIZE)
  seamtrack_add_test(recorder_tsan_tests
    LABELS firmware liveview no_asan
    SOURCES recorder_race_test.cpp ${PROJECT_SOURCE_DIR}/firmware/src/recorder.cpp
    DEPS seamtrack::core seamtrack::net seamtrack::vision seamtrack::sim opencv_imgcodecs)
  target_include_directories(recorder_tsan_tests PRIVATE ${PROJECT_SOURCE_DIR}/firmware/include)
  target_compile_options(recorder_tsan_tests PRIVATE -fsanitize=thread -fno-omit-frame-pointer)
  target_link_options(recorder_tsan_tests PRIVATE -fsanitize=thread)
endif()
