# The `seamtrack` command-line tool. Each subcommand is one cmd_*.cpp file
# that registers itself (command.hpp). Sensor-side subcommands build
# everywhere; the others only in the full (host) build.
set(cli_sources src/main.cpp src/cmd_sensor.cpp)
set(cli_deps seamtrack::core nlohmann_json::nlohmann_json CLI11::CLI11)

# Sensor-side subcommands (also in the aarch64 build): file -> module.
foreach(cmd render process probe)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/src/cmd_${cmd}.cpp)
    list(APPEND cli_sources src/cmd_${cmd}.cpp)
  endif()
endforeach()
if(TARGET seamtrack::vision)
  list(APPEND cli_deps seamtrack::vision)
endif()
if(TARGET seamtrack::net)
  list(APPEND cli_deps seamtrack::net)
endif()
if(TARGET seamtrack::firmware)
  list(APPEND cli_deps seamtrack::firmware)
endif()

if(NOT SEAMTRACK_SENSOR_ONLY)
  foreach(cmd calib demo)
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/src/cmd_${cmd}.cpp)
      list(APPEND cli_sources src/cmd_${cmd}.cpp)
    endif()
  endforeach()
  list(APPEND cli_deps seamtrack::robot seamtrack::calib)
endif()

seamtrack_add_executable(seamtrack SOURCES ${cli_sources} DEPS ${cli_deps})
target_compile_definitions(seamtrack PRIVATE SEAMTRACK_VERSION="${PROJECT_VERSION}")
install(TARGETS seamtrack RUNTIME DESTINATION bin COMPONENT sensor)
