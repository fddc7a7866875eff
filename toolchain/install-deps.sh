#!/usr/bin/env bash
# Installs everything seamtrack needs to build and test, from Debian bookworm's
# own packages, nothing else. Idempotent: when every package is present it
# exits within a second without touching apt.
#
#   toolchain/install-deps.sh            native build + tests
#   toolchain/install-deps.sh --arm64    also the aarch64 cross compiler,
#                                        qemu-user-static to run the tests, and
#                                        an arm64 sysroot with the -dev
#                                        libraries (SEAMTRACK_ARM64_SYSROOT,
#                                        default /opt/seamtrack-sysroot/arm64)
#
# Runs as root (as CI does); elsewhere it re-runs itself through sudo.
#
# Why a sysroot and not multiarch arm64 -dev packages in this root: bookworm's
# libyaml-cpp-dev and libopenexr-dev (pulled in by libopencv-imgcodecs-dev) are
# not Multi-Arch: same, so installing their arm64 flavour removes the amd64
# one (and with it libopencv-dev); and every Multi-Arch: same library must be
# at the very same version for both architectures, which upgrades the build
# machine's own libc, systemd, ... The sysroot is the arm64 packages unpacked
# into a directory by mmdebstrap (variant "extract": nothing of arm64 runs, no
# binfmt needed), from the machine's own apt sources.
set -euo pipefail

want_arm64=0
for arg in "$@"; do
  case "$arg" in
    --arm64) want_arm64=1 ;;
    -h|--help) sed -n '2,13p' "$0"; exit 0 ;;
    *) echo "install-deps.sh: unknown option '$arg' (try --help)" >&2; exit 2 ;;
  esac
done

# Build tools and libraries for the host architecture (clang-14 and its
# runtime libraries: the libFuzzer targets, fuzz/README.md).
native=(
  build-essential cmake ninja-build pkgconf git ca-certificates
  libeigen3-dev libceres-dev libopencv-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libspdlog-dev libfmt-dev libyaml-cpp-dev libcli11-dev nlohmann-json3-dev
  libaravis-dev libusb-1.0-0-dev libcpp-httplib-dev
  iproute2 procps stress-ng
  tshark chromium
  clang-14 libclang-rt-14-dev
)
# Libraries the sensor-side code (core, net, vision, firmware, the cli) links,
# for arm64, into the sysroot. libopencv-dev, not only the -core/-imgproc/...
# parts: its OpenCVConfig.cmake checks that every module's library exists.
arm64_sysroot_pkgs=(
  libc6-dev libstdc++-12-dev
  libeigen3-dev libopencv-dev libgtest-dev libgmock-dev libbenchmark-dev
  libspdlog-dev libfmt-dev libyaml-cpp-dev libcli11-dev nlohmann-json3-dev
  libaravis-dev libusb-1.0-0-dev libcpp-httplib-dev
)
arm64_tools=(g++-aarch64-linux-gnu qemu-user-static mmdebstrap dpkg-dev file)
sysroot=${SEAMTRACK_ARM64_SYSROOT:-/opt/seamtrack-sysroot/arm64}
sysroot_stamp="bookworm arm64: ${arm64_sysroot_pkgs[*]}"

packages=("${native[@]}")
if [ "$want_arm64" = 1 ]; then
  packages+=("${arm64_tools[@]}")
fi

missing=()
for p in "${packages[@]}"; do
  status=$(dpkg-query -W -f='${db:Status-Status}' "$p" 2>/dev/null || true)
  [ "$status" = installed ] || missing+=("$p")
done
need_sysroot=0
if [ "$want_arm64" = 1 ] &&
   [ "$(cat "$sysroot/.seamtrack-sysroot" 2>/dev/null)" != "$sysroot_stamp" ]; then
  need_sysroot=1
fi
if [ ${#missing[@]} -eq 0 ] && [ "$need_sysroot" = 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present$([ "$want_arm64" = 1 ] && echo ", arm64 sysroot $sysroot up to date")"
  exit 0
fi

if [ "$(id -u)" -ne 0 ]; then
  exec sudo SEAMTRACK_ARM64_SYSROOT="$sysroot" "$0" "$@"
fi

export DEBIAN_FRONTEND=noninteractive
if [ ${#missing[@]} -gt 0 ]; then
  echo "install-deps: installing ${#missing[@]} packages: ${missing[*]}"
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

if [ "$need_sysroot" = 1 ]; then
  # Same apt sources as this machine (deb822 file first, then the classic one);
  # without either, mmdebstrap's defaults for bookworm.
  sources=()
  for f in /etc/apt/sources.list.d/debian.sources /etc/apt/sources.list; do
    if [ -s "$f" ] && grep -q '^[^#]' "$f"; then sources=("$f"); break; fi
  done
  echo "install-deps: making the arm64 sysroot $sysroot (a few minutes)"
  rm -rf "$sysroot.tmp"
  mkdir -p "$(dirname "$sysroot")"
  mmdebstrap --quiet --variant=extract --architectures=arm64 --mode=root \
    --format=directory --include="$(IFS=,; echo "${arm64_sysroot_pkgs[*]}")" \
    bookworm "$sysroot.tmp" "${sources[@]}"
  # Absolute symlinks (libm.so -> /lib/aarch64-linux-gnu/libm.so.6, ...) would
  # point into the build machine: make them relative inside the sysroot.
  find "$sysroot.tmp" -type l -lname '/*' -not -path "$sysroot.tmp/dev/*" -print0 |
    while IFS= read -r -d '' link; do
      target=$(readlink "$link")
      ln -sfn "$(realpath -s -m --relative-to="$(dirname "$link")" "$sysroot.tmp$target")" "$link"
    done
  # No maintainer scripts ran, so update-alternatives did not make the BLAS /
  # LAPACK links that OpenCV's libraries are linked against: make them.
  libdir="$sysroot.tmp/usr/lib/aarch64-linux-gnu"
  for alt in blas lapack; do
    for so in "lib$alt.so.3" "lib$alt.so"; do
      if [ -e "$libdir/$alt/$so" ] && [ ! -e "$libdir/$so" ]; then
        ln -s "$alt/$so" "$libdir/$so"
      fi
    done
  done
  echo "$sysroot_stamp" >"$sysroot.tmp/.seamtrack-sysroot"
  rm -rf "$sysroot"
  mv "$sysroot.tmp" "$sysroot"
  echo "install-deps: arm64 sysroot ready ($(du -sh "$sysroot" | cut -f1))"
fi
echo "install-deps: done"
