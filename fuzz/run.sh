#!/usr/bin/env bash
# Builds the libFuzzer targets (preset `fuzz`: clang-14, ASan+UBSan) and runs
# each for a while, one after the other (fuzz/README.md).
#
#   fuzz/run.sh                    every target 30 s (what CI runs)
#   fuzz/run.sh --seconds 600      every target 10 min (the long run)
#   fuzz/run.sh --seconds 60 datagram pipeline    only these targets
#   fuzz/run.sh --no-build ...     use the targets already built
#
# Each target starts from its committed seeds (fuzz/corpus/<target>/) plus
# what earlier runs found (build/fuzz/corpus/<target>/, kept between runs);
# inputs that crash are written to build/fuzz/artifacts/<target>/, the log to
# build/fuzz/logs/<target>.log. Prints executions per target and in total;
# exits 1 when any target found a crash, a sanitizer report, a leak or a
# timeout.
set -euo pipefail
cd "$(dirname "$0")/.."

seconds=30
build=1
targets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) seconds=$2; shift 2 ;;
    --seconds=*) seconds=${1#*=}; shift ;;
    --no-build) build=0; shift ;;
    -h|--help) sed -n '2,17p' "$0"; exit 0 ;;
    -*) echo "run.sh: unknown option '$1' (try --help)" >&2; exit 2 ;;
    *) targets+=("$1"); shift ;;
  esac
done
all=(datagram daemon_config sensor_model render_scenario calib_handeye calib_laser_plane
     calib_delay pipeline)
[ ${#targets[@]} -gt 0 ] || targets=("${all[@]}")

# The dictionary and the largest input of each target.
dict_of() {
  case "$1" in
    datagram) echo fuzz/dict/protocol.dict ;;
    calib_delay) echo fuzz/dict/csv.dict ;;
    pipeline) echo "" ;;
    *) echo fuzz/dict/yaml.dict ;;
  esac
}
max_len_of() {
  case "$1" in
    datagram) echo 1600 ;;       # just past the 1472-byte limit
    pipeline) echo 8192 ;;       # header + a few rows of pixels (tiled to fill the ROI)
    *) echo 16384 ;;             # the YAML / CSV seeds are <= 10 kB
  esac
}

out=build/fuzz
if [ "$build" = 1 ]; then
  cmake --preset fuzz >/dev/null
  cmake --build --preset fuzz -j "$(nproc 2>/dev/null || echo 2)" --target fuzz_all
fi
mkdir -p "$out/logs"

failed=0
total=0
printf '%-18s %12s %10s %8s  %s\n' target executions exec/s seconds result
for t in "${targets[@]}"; do
  bin="$out/fuzz/fuzz_$t"
  [ -x "$bin" ] || { echo "run.sh: $bin not built" >&2; exit 2; }
  work="$out/corpus/$t"
  mkdir -p "$work" "$out/artifacts/$t"
  dict=$(dict_of "$t")
  args=(-max_total_time="$seconds" -max_len="$(max_len_of "$t")" -timeout=25
        -rss_limit_mb=2048 -print_final_stats=1 -artifact_prefix="$out/artifacts/$t/")
  [ -n "$dict" ] && args+=(-dict="$dict")
  log="$out/logs/$t.log"
  start=$(date +%s)
  set +e
  UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    "$bin" "${args[@]}" "$work" "fuzz/corpus/$t" >"$log" 2>&1
  rc=$?
  set -e
  took=$(( $(date +%s) - start ))
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
  if [ "$rc" = 0 ] && ! grep -q -E 'ERROR: (AddressSanitizer|LeakSanitizer|libFuzzer)|runtime error:' "$log"; then
    result=ok
  else
    result="FAILED (exit $rc; see $log and $out/artifacts/$t/)"
    failed=1
  fi
  total=$(( total + ${execs:-0} ))
  printf '%-18s %12s %10s %8s  %s\n' "$t" "${execs:-?}" "${rate:-?}" "$took" "$result"
done
printf '%-18s %12s\n' total "$total"
exit "$failed"
