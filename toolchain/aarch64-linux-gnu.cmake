# CMake toolchain file: cross build for 64-bit Arm sensor computers
# (aarch64-linux-gnu, Debian bookworm userland) with Debian's cross compiler.
#
#   toolchain/install-deps.sh --arm64          # compiler, qemu, the sysroot
#   cmake --preset aarch64 && cmake --build --preset aarch64 -j2
#   ctest --preset aarch64                      # runs the tests under qemu
#
# The target libraries come from an arm64 sysroot made by install-deps.sh
# (mmdebstrap, the "extract" variant: the arm64 packages of Debian bookworm
# unpacked into a directory, no arm64 code run). Multiarch -dev packages in the
# build machine's own root cannot be used: libyaml-cpp-dev and libopenexr-dev
# (which libopencv-imgcodecs-dev needs) are not Multi-Arch: same, so their
# arm64 flavour would remove the amd64 one. toolchain/README.md says more.
#
# Where the sysroot is: -DSEAMTRACK_ARM64_SYSROOT=..., else the environment
# variable of the same name, else /opt/seamtrack-sysroot/arm64 (the default of
# install-deps.sh).

set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_LIBRARY_ARCHITECTURE aarch64-linux-gnu)

# try_compile projects re-read this file: hand them the sysroot choice.
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES SEAMTRACK_ARM64_SYSROOT)

if(NOT SEAMTRACK_ARM64_SYSROOT)
  if(DEFINED ENV{SEAMTRACK_ARM64_SYSROOT} AND NOT "$ENV{SEAMTRACK_ARM64_SYSROOT}" STREQUAL "")
    set(SEAMTRACK_ARM64_SYSROOT "$ENV{SEAMTRACK_ARM64_SYSROOT}")
  else()
    set(SEAMTRACK_ARM64_SYSROOT /opt/seamtrack-sysroot/arm64)
  endif()
endif()
if(NOT EXISTS "${SEAMTRACK_ARM64_SYSROOT}/usr/lib/aarch64-linux-gnu/libc.so")
  message(FATAL_ERROR
    "aarch64 toolchain: no arm64 sysroot at '${SEAMTRACK_ARM64_SYSROOT}' "
    "(no usr/lib/aarch64-linux-gnu/libc.so there). Make it with "
    "'toolchain/install-deps.sh --arm64', or point SEAMTRACK_ARM64_SYSROOT at one.")
endif()
set(SEAMTRACK_ARM64_SYSROOT "${SEAMTRACK_ARM64_SYSROOT}" CACHE PATH "arm64 sysroot (install-deps.sh --arm64)")

# Debian's cross compiler (g++-aarch64-linux-gnu), the same GCC 12 as the
# sysroot's libstdc++.
set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
set(CMAKE_SYSROOT "${SEAMTRACK_ARM64_SYSROOT}")

# Libraries, headers and CMake package files only from the sysroot; programs
# (pkg-config, protoc, ...) from the build machine.
set(CMAKE_FIND_ROOT_PATH "${SEAMTRACK_ARM64_SYSROOT}")
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)

# pkg-config (Aravis) reads the sysroot's .pc files and prefixes their paths.
set(ENV{PKG_CONFIG_DIR} "")
set(ENV{PKG_CONFIG_PATH} "")
set(ENV{PKG_CONFIG_LIBDIR}
    "${SEAMTRACK_ARM64_SYSROOT}/usr/lib/aarch64-linux-gnu/pkgconfig:${SEAMTRACK_ARM64_SYSROOT}/usr/share/pkgconfig")
set(ENV{PKG_CONFIG_SYSROOT_DIR} "${SEAMTRACK_ARM64_SYSROOT}")

# The sysroot's shared libraries are found by the linker through the
# dependencies of dependencies (OpenCV -> TBB, Aravis -> GLib, ...).
set(CMAKE_EXE_LINKER_FLAGS_INIT
    "-Wl,-rpath-link,${SEAMTRACK_ARM64_SYSROOT}/usr/lib/aarch64-linux-gnu:${SEAMTRACK_ARM64_SYSROOT}/lib/aarch64-linux-gnu")
set(CMAKE_SHARED_LINKER_FLAGS_INIT "${CMAKE_EXE_LINKER_FLAGS_INIT}")

# Tests (and gtest_discover_tests) run the aarch64 binaries through qemu-user,
# with the sysroot as the root for the dynamic loader and libraries.
find_program(SEAMTRACK_QEMU_AARCH64 NAMES qemu-aarch64-static qemu-aarch64
             PATHS /usr/bin NO_CMAKE_FIND_ROOT_PATH)
if(SEAMTRACK_QEMU_AARCH64)
  set(CMAKE_CROSSCOMPILING_EMULATOR "${SEAMTRACK_QEMU_AARCH64};-L;${SEAMTRACK_ARM64_SYSROOT}")
else()
  message(WARNING "aarch64 toolchain: qemu-aarch64-static not found; the tests cannot run here "
                  "(install qemu-user-static, or 'toolchain/install-deps.sh --arm64')")
endif()
