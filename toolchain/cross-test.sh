#!/usr/bin/env bash
# The aarch64 check, in one command: cross-builds the sensor-side parts (core,
# net, vision, sim, firmware, the sensor-side `seamtrack` subcommands, seamtrackd
# and their tests) with toolchain/aarch64-linux-gnu.cmake, runs the tests under
# qemu-user (ctest, CMAKE_CROSSCOMPILING_EMULATOR), then builds and runs the
# same tests natively and checks that both runs have the same tests, by name,
# and that both pass. Prints how long each step took.
#
#   toolchain/cross-test.sh                 everything
#   SEAMTRACK_JOBS=N toolchain/...          build/test jobs (default 2)
#   SEAMTRACK_SKIP_NATIVE=1 toolchain/...   only the emulated run (no compare)
#
# Build directories: build/aarch64 (the `aarch64` preset) and build/deploy
# (native, sensor-only, the same one toolchain/package-test.sh packages from).
# Tests labelled `hardware` (opt-in), `deploy` (the packaging round trip) and
# `aravis` (the Aravis fake cameras: under qemu-user the GigE Vision fake
# camera's frames time out; they run natively with `ctest -L aravis`) are left
# out of both runs. Exits non-zero on any failure or mismatch.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=${SEAMTRACK_JOBS:-2}
native_dir=build/deploy
exclude='hardware|deploy|aravis'
logdir=build/cross-test
mkdir -p "$logdir"

now() { date +%s; }
declare -A took
step() { # step NAME COMMAND...: runs and times COMMAND, returns its status
  local name=$1 start rc=0
  shift
  start=$(now)
  echo "== $name"
  "$@" || rc=$?
  took[$name]=$(($(now) - start))
  return "$rc"
}
# The tests one ctest build directory would run, sorted by name.
test_names() {
  ctest --test-dir "$1" -N --label-exclude "$exclude" |
    sed -n 's/^ *Test *#[0-9]*: //p' | sort
}
# Runs ctest, keeps its log, and prints "<total> <failed> <not run>".
run_ctest() {
  local log=$1
  shift
  local rc=0
  ctest "$@" -j "$jobs" --label-exclude "$exclude" --output-on-failure >"$log" 2>&1 || rc=$?
  tail -n 25 "$log"
  local total failed notrun
  total=$(sed -n 's/.* tests failed out of \([0-9]*\).*/\1/p' "$log" | tail -n1)
  failed=$(sed -n 's/.*tests passed, \([0-9]*\) tests failed out of.*/\1/p' "$log" | tail -n1)
  notrun=$(grep -c '(Not Run)\|(Skipped)\|(Disabled)' "$log" || true)
  echo "${total:-0} ${failed:-0} ${notrun:-0}" >"$log.counts"
  return "$rc"
}

total_start=$(now)
step deps toolchain/install-deps.sh --arm64
step configure-aarch64 cmake --preset aarch64 --log-level=WARNING
step build-aarch64 cmake --build --preset aarch64 -j "$jobs"
emulated_rc=0
step test-aarch64-qemu run_ctest "$logdir/aarch64.log" --preset aarch64 || emulated_rc=$?
read -r e_total e_failed e_notrun <"$logdir/aarch64.log.counts"

if [ "${SEAMTRACK_SKIP_NATIVE:-0}" = 1 ]; then
  echo "== emulated aarch64: $e_total tests, $e_failed failed, $e_notrun not run/skipped (native run skipped)"
  exit "$emulated_rc"
fi

step configure-native cmake --preset default -B "$native_dir" --log-level=WARNING \
  -DSEAMTRACK_SENSOR_ONLY=ON -DSEAMTRACK_BUILD_BENCH=OFF
step build-native cmake --build "$native_dir" -j "$jobs"
native_rc=0
step test-native run_ctest "$logdir/native.log" --test-dir "$native_dir" || native_rc=$?
read -r n_total n_failed n_notrun <"$logdir/native.log.counts"

test_names build/aarch64 >"$logdir/aarch64.tests"
test_names "$native_dir" >"$logdir/native.tests"
same=1
if ! diff -u "$logdir/native.tests" "$logdir/aarch64.tests" >"$logdir/tests.diff"; then
  same=0
fi

echo
echo "== summary (seconds)"
for name in deps configure-aarch64 build-aarch64 test-aarch64-qemu configure-native build-native test-native; do
  printf '  %-20s %5s\n' "$name" "${took[$name]:-?}"
done
printf '  %-20s %5s\n' total $(($(now) - total_start))
echo "  native  (amd64):        $n_total tests, $n_failed failed, $n_notrun not run/skipped"
echo "  emulated (aarch64/qemu): $e_total tests, $e_failed failed, $e_notrun not run/skipped"
status=0
if [ "$same" = 0 ] || [ "$n_total" != "$e_total" ]; then
  echo "cross-test: the two runs do not have the same tests (- native, + aarch64):" >&2
  cat "$logdir/tests.diff" >&2
  status=1
fi
if [ "$emulated_rc" != 0 ] || [ "$native_rc" != 0 ]; then
  echo "cross-test: failures (logs: $logdir/aarch64.log, $logdir/native.log)" >&2
  status=1
fi
if [ "$e_total" = 0 ]; then
  echo "cross-test: no test ran" >&2
  status=1
fi
[ "$status" = 0 ] && echo "cross-test: OK, the same $e_total tests pass natively and under qemu-aarch64"
exit "$status"
