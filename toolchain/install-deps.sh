#!/usr/bin/env bash
# Installs everything seamtrack needs to build and test, from Debian bookworm's
# own packages, nothing else. Idempotent: when every package is present it
# exits within a second without touching apt.
#
#   toolchain/install-deps.sh            native build + tests
#   toolchain/install-deps.sh --arm64    also the aarch64 cross compiler, the
#                                        arm64 -dev libraries (multiarch) and
#                                        qemu-user-static to run the tests
#
# Runs as root (as CI does); elsewhere it re-runs itself through sudo.
set -euo pipefail

want_arm64=0
for arg in "$@"; do
  case "$arg" in
    --arm64) want_arm64=1 ;;
    -h|--help) sed -n '2,12p' "$0"; exit 0 ;;
    *) echo "install-deps.sh: unknown option '$arg' (try --help)" >&2; exit 2 ;;
  esac
done

# Build tools and libraries for the host architecture.
native=(
  build-essential cmake ninja-build pkgconf git ca-certificates
  libeigen3-dev libceres-dev libopencv-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libspdlog-dev libfmt-dev libyaml-cpp-dev libcli11-dev nlohmann-json3-dev
  libaravis-dev libusb-1.0-0-dev
  iproute2 procps
)
# Libraries the sensor-side code (net, vision, firmware) links, for arm64.
arm64_libs=(
  libeigen3-dev libopencv-core-dev libopencv-imgproc-dev libopencv-imgcodecs-dev
  libopencv-calib3d-dev libgtest-dev libgmock-dev libbenchmark-dev
  libspdlog-dev libfmt-dev libyaml-cpp-dev libcli11-dev nlohmann-json3-dev
  libaravis-dev libusb-1.0-0-dev
)
arm64_tools=(g++-aarch64-linux-gnu qemu-user-static binfmt-support dpkg-dev file)

packages=("${native[@]}")
if [ "$want_arm64" = 1 ]; then
  packages+=("${arm64_tools[@]}")
  for p in "${arm64_libs[@]}"; do
    case "$p" in
      libeigen3-dev|libcli11-dev|nlohmann-json3-dev) ;;   # header-only, arch: all
      *) packages+=("$p:arm64") ;;
    esac
  done
fi

missing=()
for p in "${packages[@]}"; do
  status=$(dpkg-query -W -f='${db:Status-Status}' "$p" 2>/dev/null || true)
  [ "$status" = installed ] || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi

if [ "$(id -u)" -ne 0 ]; then
  exec sudo "$0" "$@"
fi

echo "install-deps: installing ${#missing[@]} packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
if [ "$want_arm64" = 1 ] && ! dpkg --print-foreign-architectures | grep -qx arm64; then
  dpkg --add-architecture arm64
fi
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "install-deps: done"
