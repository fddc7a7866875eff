#!/usr/bin/env bash
# The daemon's result path under a competing load: builds
# firmware_load and runs it with `stress-ng --cpu 2` beside it.
# Default: 10,000 triggers at 250 Hz (40 s). The full run:
#   bench/run-firmware-load.sh --count 100000     (400 s; run it in the background)
# Needs stress-ng (toolchain/install-deps.sh) and SCHED_FIFO (root or CAP_SYS_NICE).
set -euo pipefail
cd "$(dirname "$0")/.."
command -v stress-ng >/dev/null || { echo "run-firmware-load.sh: stress-ng not installed" >&2; exit 2; }
BUILD=${BUILD:-build/bench-firmware}
[ -f "$BUILD/build.ninja" ] || cmake --preset default -B "$BUILD" >/dev/null
cmake --build "$BUILD" --target firmware_load -j2 >/dev/null
exec "$BUILD/bench/firmware_load" "$@"
