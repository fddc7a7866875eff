# seamtrack::firmware (README.md, "The parts"): camera backends, real-time
# set-up, configuration and the daemon core; `seamtrackd` is its executable.
set(firmware_sources
  src/camera.cpp src/sim_camera.cpp src/sim_pose_channel.cpp src/realtime.cpp src/daemon_config.cpp
  src/daemon.cpp src/live_view.cpp src/recorder.cpp)
# The live view's HTTP server: Debian's cpp-httplib, built as a library
# (its .pc file carries the defines the library was built with).
find_package(PkgConfig REQUIRED)
pkg_check_modules(CPP_HTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)
set(firmware_private_deps Threads::Threads PkgConfig::CPP_HTTPLIB)
if(SEAMTRACK_WITH_ARAVIS)
  list(APPEND firmware_sources src/aravis_camera.cpp)
  list(APPEND firmware_private_deps PkgConfig::ARAVIS)
endif()
seamtrack_add_library(firmware
  SOURCES ${firmware_sources}
  PUBLIC_DEPS seamtrack::core seamtrack::net seamtrack::vision seamtrack::sim
  PRIVATE_DEPS ${firmware_private_deps})
if(SEAMTRACK_WITH_ARAVIS)
  target_compile_definitions(seamtrack_firmware PUBLIC SEAMTRACK_HAVE_ARAVIS=1)
endif()

# The live view's page (web/index.html), embedded at configure time as the
# bytes of a C array: no build step, nothing to install or find at run time.
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/web/index.html)
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/web/index.html live_view_page_hex HEX)
string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," live_view_page_bytes "${live_view_page_hex}")
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/generated/live_view_page.inc "${live_view_page_bytes}\n")
target_include_directories(seamtrack_firmware PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)

seamtrack_add_executable(seamtrackd SOURCES src/seamtrackd_main.cpp src/startup_check.cpp
  DEPS seamtrack::firmware CLI11::CLI11 Threads::Threads)
target_compile_definitions(seamtrackd PRIVATE SEAMTRACK_VERSION="${PROJECT_VERSION}")

# The sensor package: the daemon, its systemd unit, an example config.
install(TARGETS seamtrackd RUNTIME DESTINATION bin COMPONENT sensor)
# The unit goes where bookworm's packages put theirs (/lib/systemd/system,
# absolute: whatever the prefix); the annotated example stays readable under
# /usr/share beside the docs. /etc gets only the conffile
# (cmake/SeamtrackPackaging.cmake).
install(FILES deploy/seamtrackd.service DESTINATION /lib/systemd/system COMPONENT sensor)
install(FILES deploy/seamtrackd.yaml DESTINATION share/seamtrack/examples COMPONENT sensor)
install(FILES README.md ${PROJECT_SOURCE_DIR}/net/PROTOCOL.md DESTINATION share/doc/seamtrack-sensor
  COMPONENT sensor)
