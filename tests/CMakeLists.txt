# One GoogleTest executable per module (seamtrack_add_test in
# cmake/SeamtrackHelpers.cmake), each in tests/<module>/.
# Labels: the module name (wireshark: net/wireshark's dissector under tshark),
# plus `slow`, `netns` (needs root to create network namespaces; skips itself
# elsewhere), `hardware` (opt-in, never in CI).
foreach(part core net render vision firmware robot trajectory calib deploy cli e2e wireshark)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt)
    if(SEAMTRACK_SENSOR_ONLY AND part MATCHES "^(robot|trajectory|calib|cli|e2e)$")
      continue()
    endif()
    add_subdirectory(${part})
  endif()
endforeach()
