#!/usr/bin/env bash
# Instructions per call of each stage after the stripe extractor, counted by
# callgrind (valgrind) over one round of vision_stages (its 108 cycling
# frames: every stage runs three times a frame, once inside
# Pipeline::process and twice on its own). A count the machine's load does
# not move; compare two builds' tables. Takes about 15 s.
#
# With --frames N: instead, per frame, the instructions of Pipeline::process
# and of each stage inside it (callgrind dumps its counts after every call
# of Pipeline::process), the N frames with the most (default 11, the slowest
# decile) with what vision_stages --frames says of them (joint, set, scene,
# columns, points, segments, status). Takes about a minute.
# Usage: bench/stage-instructions.sh [build-dir] [--frames [N]]
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="$here/build/default"
if [ $# -gt 0 ] && [ "$1" != "--frames" ]; then build="$1"; shift; fi
frames=0
if [ $# -gt 0 ]; then
  [ "$1" = "--frames" ] || { echo "usage: stage-instructions.sh [build-dir] [--frames [N]]" >&2; exit 2; }
  frames="${2:-11}"
fi
command -v valgrind >/dev/null || { echo "stage-instructions: valgrind is not installed" >&2; exit 1; }
cmake --build "$build" --target vision_stages -j2 >/dev/null
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
stages="StripeExtractor::extract( recover_steep_faces( build_profile( mark_reflection_runs( Segmenter::segment( measure_seam( mark_twin_runs( reread_twin_columns( Pipeline::process("

if [ "$frames" = 0 ]; then
  SEAMTRACK_BENCH_STAGE_ROUNDS=1 valgrind --tool=callgrind --callgrind-out-file="$out/cg" \
    "$build/bench/vision_stages" >/dev/null 2>&1
  # callgrind_annotate's callee tree: every call arc ('>' line: the cost of
  # all the calls along it, inlined code included, and their count) once,
  # under its caller (calls of a function from itself not counted again).
  callgrind_annotate --inclusive=yes --tree=calling --threshold=100 --auto=no "$out/cg" 2>/dev/null |
    awk -v stages="$stages" '
    BEGIN { n = split(stages, want, " ") }
    / \*  / { caller = $0 }
    / >   / {
      callee = substr($0, index($0, " >   ") + 5)
      for (i = 1; i <= n; ++i)
        if (index(callee, "::" want[i]) && !index(caller, "::" want[i]) && match(callee, /\([0-9]+x\)/)) {
        v = $1; gsub(",", "", v); total[i] += v; count[i] += substr(callee, RSTART + 1, RLENGTH - 3)
      }
    }
    END {
      printf "%-28s %12s %8s\n", "function", "instr/call", "calls"
      for (i = 1; i <= n; ++i)
        if (count[i] > 0) printf "%-28s %12.0f %8d\n", want[i], total[i] / count[i], count[i]
    }'
  exit 0
fi

# Per frame: vision_stages' first round calls Pipeline::process once per
# frame, in the cycle's order, so dump k + 1 holds frame k's call.
SEAMTRACK_BENCH_STAGE_ROUNDS=1 "$build/bench/vision_stages" --frames | awk '
  /^slowest frames/ { on = 1; next }
  on && $1 ~ /^[0-9]+$/ { print $1, $2, $3, $4, $5, $6, $7, $8, $9 }' | sort -n >"$out/labels"
SEAMTRACK_BENCH_STAGE_ROUNDS=1 valgrind --tool=callgrind --callgrind-out-file="$out/cg" \
  --dump-after='seamtrack::vision::Pipeline::process*' "$build/bench/vision_stages" >/dev/null 2>&1
n="$(wc -l <"$out/labels")"
for k in $(seq 1 "$n"); do
  # The stages' calls from Pipeline::process, and Pipeline::process's own.
  callgrind_annotate --inclusive=yes --tree=calling --threshold=100 --auto=no "$out/cg.$k" 2>/dev/null |
    awk -v stages="$stages" -v frame=$((k - 1)) '
    BEGIN { n = split(stages, want, " ") }
    / \*  / { caller = $0 }
    / >   / {
      callee = substr($0, index($0, " >   ") + 5)
      for (i = 1; i <= n; ++i) {
        if (!index(callee, "::" want[i])) continue
        if (i == n) mine = !index(caller, "::" want[i])
        else mine = index(caller, "::Pipeline::process(") > 0
        if (mine) { v = $1; gsub(",", "", v); total[i] += v }
      }
    }
    END { printf "%d", frame; for (i = 1; i <= n; ++i) printf " %d", total[i]; printf "\n" }'
done >"$out/counts"
printf '%5s %-9s %-5s %3s %6s %6s %6s %4s %-12s %9s %9s %9s %9s %9s %9s %9s %9s\n' frame joint set '#' \
  cols filled points segs status process extract steep profile marks segment seam twins
awk 'NR == FNR { label[$1] = $0; next } { print label[$1], $2, $3, $4, $5, $6, $7, $8 + $9, $10 }' \
  "$out/labels" "$out/counts" | sort -k17,17nr | head -n "$frames" |
  awk '{ printf "%5d %-9s %-5s %3d %6d %6d %6d %4d %-12s %9d %9d %9d %9d %9d %9d %9d %9d\n",
         $1, $2, $3, $4, $5, $6, $7, $8, $9, $17, $10, $11, $12, $13, $14, $15, $16 }'
# The median frame's instructions, the p99 frame's (nearest rank) and the
# slowest decile's mean, for the tail's ratio (issue 20: p99 / median).
awk '{ print $10 }' "$out/counts" | sort -n | awk '{ v[NR] = $1 } END {
  m = v[int((NR + 1) / 2)]; p = v[int((99 * NR + 99) / 100)]; d = int((NR + 9) / 10)
  for (i = NR - d + 1; i <= NR; ++i) t += v[i]
  printf "median frame: Pipeline::process %d instructions (%d frames)\n", m, NR
  printf "p99 frame: %d (%.2f x the median); slowest %d frames: %.0f on average (%.2f x)\n",
         p, p / m, d, t / d, t / d / m }'
