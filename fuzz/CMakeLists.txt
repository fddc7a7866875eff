# libFuzzer targets (fuzz/README.md). Built only with SEAMTRACK_FUZZ=ON
# (preset `fuzz`: clang-14, every part with ASan+UBSan and fuzzer coverage).
# Each target is one executable fuzz_<name>; its seed corpus is
# fuzz/corpus/<name>/ and fuzz/run.sh runs them.
set(SEAMTRACK_FUZZ_TARGETS "" CACHE INTERNAL "")

function(seamtrack_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(fuzz_${name} ${ARG_SOURCES})
  target_link_libraries(fuzz_${name} PRIVATE ${ARG_DEPS})
  target_compile_definitions(fuzz_${name} PRIVATE SEAMTRACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  seamtrack_target_defaults(fuzz_${name})
  set(SEAMTRACK_FUZZ_TARGETS ${SEAMTRACK_FUZZ_TARGETS} fuzz_${name} CACHE INTERNAL "")
endfunction()

seamtrack_add_fuzzer(datagram SOURCES fuzz_datagram.cpp DEPS seamtrack::net)
seamtrack_add_fuzzer(daemon_config SOURCES fuzz_daemon_config.cpp DEPS seamtrack::firmware)
seamtrack_add_fuzzer(sensor_model SOURCES fuzz_sensor_model.cpp DEPS seamtrack::core)
seamtrack_add_fuzzer(render_scenario SOURCES fuzz_render_scenario.cpp DEPS seamtrack::sim)
seamtrack_add_fuzzer(calib_handeye SOURCES fuzz_calib_handeye.cpp DEPS seamtrack::calib)
seamtrack_add_fuzzer(calib_laser_plane SOURCES fuzz_calib_laser_plane.cpp DEPS seamtrack::calib)
seamtrack_add_fuzzer(calib_delay SOURCES fuzz_calib_delay.cpp DEPS seamtrack::calib)
seamtrack_add_fuzzer(pipeline SOURCES fuzz_pipeline.cpp DEPS seamtrack::vision)

add_custom_target(fuzz_all DEPENDS ${SEAMTRACK_FUZZ_TARGETS})
