#!/usr/bin/env bash
# Builds vision_bench (RelWithDebInfo = -O2, the shipping build) and runs it
# pinned to one core with repetitions; prints, at the end, the cycling figures
# (108 distinct rendered frames one after the other: median and p99 per frame
# of the pipeline, the naive OpenCV baseline and the Sobel edge-pair
# baseline, and their ratios) and the single-frame table.
# Usage: bench/run-vision.sh [build-dir] [extra benchmark flags...]
#   SEAMTRACK_BENCH_CYCLE_ROUNDS=N   rounds of the cycling runner (default 20; 0: skip it)
#   SEAMTRACK_BENCH_CYCLE_MODE=extract|cycle|repeat   only the extraction cycling, the
#     pipeline cycling, or each frame repeated, untimed (for perf / callgrind; with
#     --benchmark_filter=none)
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$here/build/bench-vision}"
shift || true
if [ ! -f "$build/build.ninja" ]; then
  cmake --preset default -B "$build" >/dev/null
fi
cmake --build "$build" --target vision_bench -j2 >/dev/null
pin=()
if command -v taskset >/dev/null; then pin=(taskset -c "${SEAMTRACK_BENCH_CPU:-1}"); fi
"${pin[@]}" "$build/bench/vision_bench" --benchmark_repetitions=7 --benchmark_report_aggregates_only=true \
  --benchmark_min_time=0.2 "$@"
