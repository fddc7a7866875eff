# The `seamtrack` command-line tool. Each subcommand is one cli/src/cmd_*.cpp
# file that registers itself (command.hpp); all of them are built in. In the
# sensor-only (aarch64) build only the sensor-side subcommands are.
file(GLOB cli_commands CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/cmd_*.cpp)
set(sensor_side_commands cmd_sensor.cpp cmd_render.cpp cmd_process.cpp cmd_probe.cpp cmd_schema.cpp)
set(cli_sources src/main.cpp)
foreach(file IN LISTS cli_commands)
  get_filename_component(name ${file} NAME)
  if(SEAMTRACK_SENSOR_ONLY AND NOT name IN_LIST sensor_side_commands)
    continue()
  endif()
  list(APPEND cli_sources ${file})
endforeach()

set(cli_deps seamtrack::core seamtrack::net seamtrack::vision seamtrack::sim seamtrack::firmware
    nlohmann_json::nlohmann_json CLI11::CLI11)
if(NOT SEAMTRACK_SENSOR_ONLY)
  # seamtrack::cli_demo: cli/include/seamtrack/cli/demo_scene.hpp, header-only,
  # what `seamtrack demo` renders for a robot scenario; its tests use it too.
  add_library(seamtrack_cli_demo INTERFACE)
  add_library(seamtrack::cli_demo ALIAS seamtrack_cli_demo)
  target_include_directories(seamtrack_cli_demo INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(seamtrack_cli_demo INTERFACE seamtrack::robot seamtrack::sim)
  list(APPEND cli_deps seamtrack::robot seamtrack::calib seamtrack::cli_demo)
endif()

seamtrack_add_executable(seamtrack SOURCES ${cli_sources} DEPS ${cli_deps})
target_include_directories(seamtrack PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_definitions(seamtrack PRIVATE SEAMTRACK_VERSION="${PROJECT_VERSION}")
if(NOT SEAMTRACK_SENSOR_ONLY)
  target_compile_definitions(seamtrack PRIVATE SEAMTRACK_CLI_ROBOT=1)
endif()
install(TARGETS seamtrack RUNTIME DESTINATION bin COMPONENT sensor)
