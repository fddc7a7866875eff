#!/usr/bin/env bash
# The daemon's trigger-path latency and highest BUSY-free rate: builds firmware_latency and prints the tables.
# Default (about 2 minutes): 30,000 triggers per latency run.
# The full run: bench/run-firmware.sh --count 100000   (about 4 minutes)
# SCHED_FIFO needs root or CAP_SYS_NICE (the FIFO run is refused otherwise).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${BUILD:-build/bench-firmware}
[ -f "$BUILD/build.ninja" ] || cmake --preset default -B "$BUILD" >/dev/null
cmake --build "$BUILD" --target firmware_latency -j2 >/dev/null
exec "$BUILD/bench/firmware_latency" "$@"
