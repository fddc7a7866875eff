cmake_minimum_required(VERSION 3.25)
project(seamtrack VERSION 0.1.0 DESCRIPTION "Laser-line seam-tracking sensor software" LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()
# RelWithDebInfo is the shipping build: full optimisation, asserts off, symbols kept.
set(CMAKE_CXX_FLAGS_RELWITHDEBINFO "-O2 -g -DNDEBUG" CACHE STRING "" FORCE)
# No fused multiply-add contraction: GCC contracts a * b + c on aarch64 by
# default (x86-64's baseline has no FMA), and the one-rounding difference
# changed seam decisions near a threshold between the two (measured with
# toolchain/cross-test.sh). The same arithmetic on both keeps their results
# the same.
add_compile_options(-ffp-contract=off)

option(SEAMTRACK_BUILD_TESTS "Build the GoogleTest suites" ON)
option(SEAMTRACK_BUILD_BENCH "Build the Google Benchmark executables" ON)
option(SEAMTRACK_SENSOR_ONLY "Build only what runs on the sensor computer (core, net, vision, sim, firmware)" OFF)
option(SEAMTRACK_WITH_ARAVIS "Build the Aravis (GenICam) camera backend" ON)
option(SEAMTRACK_SANITIZE "Build with ASan+UBSan" OFF)
# libFuzzer targets (fuzz/README.md): clang only, in their own build dir
# (preset `fuzz`); every part is built with ASan+UBSan and fuzzer coverage.
option(SEAMTRACK_FUZZ "Build the libFuzzer targets in fuzz/ (clang)" OFF)
if(SEAMTRACK_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "SEAMTRACK_FUZZ needs clang (cmake --preset fuzz uses clang++-14)")
  endif()
  add_compile_options(-fsanitize=address,undefined,fuzzer-no-link -fno-omit-frame-pointer
    -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(SeamtrackHelpers)

# ---- dependencies: Debian bookworm packages only (toolchain/install-deps.sh) ----
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
find_package(yaml-cpp REQUIRED)
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)
if(NOT SEAMTRACK_SENSOR_ONLY)
  find_package(Ceres REQUIRED)
endif()
if(SEAMTRACK_WITH_ARAVIS)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)
endif()
if(SEAMTRACK_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
endif()
if(SEAMTRACK_BUILD_BENCH)
  find_package(benchmark REQUIRED)
endif()

# ---- the parts (README.md, "The parts"); core holds what every part shares ----
add_subdirectory(core)
add_subdirectory(net)
add_subdirectory(vision)
add_subdirectory(sim)
add_subdirectory(firmware)
if(NOT SEAMTRACK_SENSOR_ONLY)
  add_subdirectory(robot)
  add_subdirectory(calib)
endif()
if(NOT SEAMTRACK_FUZZ)
  add_subdirectory(cli)
endif()
if(SEAMTRACK_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(SEAMTRACK_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(SEAMTRACK_FUZZ)
  add_subdirectory(fuzz)
endif()

include(SeamtrackPackaging OPTIONAL)
