seamtrack_add_test(firmware_tests
  LABELS firmware
  SOURCES test_support.cpp daemon_test.cpp config_test.cpp camera_test.cpp
  DEPS seamtrack::firmware seamtrack::net seamtrack::vision
  TIMEOUT 600)
add_dependencies(firmware_tests seamtrackd)
target_compile_definitions(firmware_tests PRIVATE SEAMTRACKD_PATH="$<TARGET_FILE:seamtrackd>")

seamtrack_add_test(firmware_netns_tests
  LABELS firmware netns
  SOURCES test_support.cpp netns_test.cpp
  DEPS seamtrack::firmware seamtrack::net seamtrack::vision)

if(SEAMTRACK_WITH_ARAVIS)
  seamtrack_add_test(firmware_aravis_tests
    LABELS firmware aravis
    SOURCES test_support.cpp aravis_test.cpp
    DEPS seamtrack::firmware seamtrack::net seamtrack::vision PkgConfig::ARAVIS)
endif()
