# firmware_latency: trigger-path latency and the highest BUSY-free rate (a runner over the real daemon
# on loopback, not a timed test): bench/run-firmware.sh builds and runs it.
seamtrack_add_executable(firmware_latency
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/firmware_latency.cpp
  DEPS seamtrack::firmware seamtrack::net CLI11::CLI11)
target_compile_definitions(firmware_latency PRIVATE SEAMTRACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# firmware_load: the result path at 250 Hz under a competing stress-ng load:
# bench/run-firmware-load.sh builds and runs it.
seamtrack_add_executable(firmware_load
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/firmware_load.cpp
  DEPS seamtrack::firmware seamtrack::net CLI11::CLI11)
target_compile_definitions(firmware_load PRIVATE SEAMTRACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# firmware_probe: the probe against a running seamtrackd, with percentiles:
# bench/firmware-soak.sh runs it against the sanitized daemon.
seamtrack_add_executable(firmware_probe
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/firmware_probe.cpp
  DEPS seamtrack::net CLI11::CLI11)
