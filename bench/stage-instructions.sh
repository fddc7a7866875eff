#!/usr/bin/env bash
# Instructions per call of each stage after the stripe extractor, counted by
# callgrind (valgrind) over one round of vision_stages (its 108 cycling
# frames: every stage runs three times a frame, once inside
# Pipeline::process and twice on its own). A count the machine's load does
# not move; compare two builds' tables. Takes about 15 s.
# Usage: bench/stage-instructions.sh [build-dir]
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$here/build/default}"
command -v valgrind >/dev/null || { echo "stage-instructions: valgrind is not installed" >&2; exit 1; }
cmake --build "$build" --target vision_stages -j2 >/dev/null
out="$(mktemp)"
trap 'rm -f "$out"' EXIT
SEAMTRACK_BENCH_STAGE_ROUNDS=1 valgrind --tool=callgrind --callgrind-out-file="$out" \
  "$build/bench/vision_stages" >/dev/null 2>&1
# callgrind_annotate's callee tree: every call arc ('>' line: the cost of
# all the calls along it, inlined code included, and their count) once,
# under its caller (calls of a function from itself not counted again).
callgrind_annotate --inclusive=yes --tree=calling --threshold=100 --auto=no "$out" 2>/dev/null | awk '
  BEGIN {
    n = split("StripeExtractor::extract( recover_steep_faces( build_profile( Segmenter::segment( " \
              "measure_seam( Pipeline::process(", want, " ")
  }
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
