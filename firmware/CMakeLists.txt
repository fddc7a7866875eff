# seamtrack::firmware (DESIGN.md section 1): camera backends, real-time
# set-up, configuration and the daemon core; `seamtrackd` is its executable.
set(firmware_sources
  src/camera.cpp src/sim_camera.cpp src/sim_pose_channel.cpp src/realtime.cpp src/daemon_config.cpp
  src/daemon.cpp)
set(firmware_private_deps Threads::Threads)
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

seamtrack_add_executable(seamtrackd SOURCES src/seamtrackd_main.cpp src/startup_check.cpp
  DEPS seamtrack::firmware CLI11::CLI11 Threads::Threads)
target_compile_definitions(seamtrackd PRIVATE SEAMTRACK_VERSION="${PROJECT_VERSION}")

# The sensor package (issue 9): the daemon, its systemd unit, an example config.
install(TARGETS seamtrackd RUNTIME DESTINATION bin COMPONENT sensor)
# The unit goes where bookworm's packages put theirs (/lib/systemd/system,
# absolute: whatever the prefix); the annotated example stays readable under
# /usr/share beside the docs. /etc gets only the conffile
# (cmake/SeamtrackPackaging.cmake).
install(FILES deploy/seamtrackd.service DESTINATION /lib/systemd/system COMPONENT sensor)
install(FILES deploy/seamtrackd.yaml DESTINATION share/seamtrack/examples COMPONENT sensor)
install(FILES README.md ${PROJECT_SOURCE_DIR}/net/PROTOCOL.md DESTINATION share/doc/seamtrack-sensor
  COMPONENT sensor)
