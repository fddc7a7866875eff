#!/usr/bin/env bash
# Installs the dependencies, builds, and runs the whole test suite. This is
# what CI runs (.ci/run). Exits non-zero if anything fails.
#
#  1. the shipping build (RelWithDebInfo, preset `default`): every test;
#  2. the ASan+UBSan build (preset `asan`) of the sensor-side parts, the code
#     that takes untrusted packets, images and config files (core, net,
#     vision, sim (the renderer), firmware) and the calibration (calib, which
#     reads user files): their tests under the sanitizers; then the
#     bad-input sweep (ctest cli_bad_input_sweep) against the sanitized
#     seamtrack and seamtrackd.
#     SEAMTRACK_ASAN_SCOPE=all sanitizes every part (about twice as long);
#     SEAMTRACK_SKIP_ASAN=1 skips step 2;
#  3. the libFuzzer targets (preset `fuzz`, clang, fuzz/README.md), each for
#     SEAMTRACK_FUZZ_SECONDS (default 30) from its seed corpus; a crash or a
#     sanitizer report fails CI. SEAMTRACK_SKIP_FUZZ=1 skips step 3.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=$(nproc 2>/dev/null || echo 2)
start=$(date +%s)

toolchain/install-deps.sh

echo "== build: default (RelWithDebInfo)"
cmake --preset default >/dev/null
cmake --build --preset default -j "$jobs"
echo "== test: default"
ctest --preset default -j "$jobs" --label-exclude "hardware|aravis"
# The Aravis fake-camera tests, after the rest (the GigE Vision fake camera
# listens on the fixed GVCP port 3956; the tests hold a ctest RESOURCE_LOCK on
# it, so they run one at a time).
echo "== test: default, Aravis fake cameras"
ctest --preset default -L aravis

if [ "${SEAMTRACK_SKIP_ASAN:-0}" != 1 ]; then
  echo "== build: asan (ASan+UBSan)"
  cmake --preset asan >/dev/null
  if [ "${SEAMTRACK_ASAN_SCOPE:-sensor}" = all ]; then
    cmake --build --preset asan -j "$jobs"
    labels='.'
  else
    targets=(core_tests net_tests render_tests vision_tests firmware_tests calib_tests seamtrackd seamtrack)
    for t in firmware_netns_tests firmware_aravis_tests; do
      if cmake --build --preset asan --target help | grep -q "^$t:"; then targets+=("$t"); fi
    done
    cmake --build --preset asan -j "$jobs" --target "${targets[@]}"
    labels='core|net|vision|render|firmware|calib'
  fi
  echo "== test: asan"
  ctest --preset asan -j "$jobs" -L "$labels" --label-exclude "hardware|no_asan|aravis"
  if [ "${SEAMTRACK_ASAN_SCOPE:-sensor}" != all ]; then
    # The bad-input sweep (tests/cli/bad_input_sweep.sh) against the sanitized
    # seamtrack and seamtrackd built above: a sanitizer report in any case
    # fails it (with SEAMTRACK_ASAN_SCOPE=all it ran with label cli above).
    echo "== test: asan, the bad-input sweep"
    ctest --preset asan -R '^cli_bad_input_sweep$'
  fi
fi
if [ "${SEAMTRACK_SKIP_FUZZ:-0}" != 1 ]; then
  echo "== fuzz: every target ${SEAMTRACK_FUZZ_SECONDS:-30} s"
  fuzz/run.sh --seconds "${SEAMTRACK_FUZZ_SECONDS:-30}"
fi
echo "== all tests passed in $(( ($(date +%s) - start) / 60 )) min"
