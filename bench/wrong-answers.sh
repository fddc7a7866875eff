#!/usr/bin/env bash
# Silent wrong answers (ok but more than 0.1 mm off) on scenes drawn at
# random, beyond the frames the accuracy suites draw by default: the
# AccuracyRandom sets (every joint, clean / noisy / hard) with FRAMES frames
# per set and seed, each frame counted once, per set and frame range.
#
#   bench/wrong-answers.sh BUILD_DIR [FRAMES [SEED...]]
#
# FRAMES defaults to 144 (the suites draw 48), SEEDs to 46..55 (seeds the
# suites and their sweeps do not use). Prints, per set and range of frame
# index (0-47: what the suites draw; 48 and on: beyond), the frames, those
# ok and within 0.1 mm, and the wrong ones, then the wrong frames by name
# (rerun one: SEAMTRACK_VISION_SEED=S SEAMTRACK_VISION_FRAMES=K+1
# SEAMTRACK_VISION_VERBOSE=1 vision_tests --gtest_filter='Cases/AccuracyRandom.*').
# AccuracyRandom also runs the committed seed (20) each time: its frames
# count only when 20 is one of the SEEDs. WRONG_ANSWERS_CASE (a case name,
# e.g. tilted_v_groove, butt_tilt, pure_step, tilted_lap, tilted_fillet)
# runs that joint alone.
set -euo pipefail
usage() { echo "usage: $0 BUILD_DIR [FRAMES [SEED...]]" >&2; exit 2; }
[[ $# -ge 1 ]] || usage
bin="$1/tests/vision/vision_tests"
[[ -x "$bin" ]] || { echo "$0: no test binary at $bin (build the default preset first)" >&2; exit 2; }
frames="${2:-144}"
[[ "$frames" =~ ^[0-9]+$ && "$frames" -ge 1 ]] || { echo "$0: FRAMES must be a positive integer, not '$frames'" >&2; exit 2; }
shift $(( $# >= 2 ? 2 : 1 ))
seeds=("$@")
[[ ${#seeds[@]} -gt 0 ]] || seeds=($(seq 46 55))
for s in "${seeds[@]}"; do
  [[ "$s" =~ ^[0-9]+$ ]] || { echo "$0: a seed must be a non-negative integer, not '$s'" >&2; exit 2; }
done
case_filter='*'
if [[ -n "${WRONG_ANSWERS_CASE:-}" ]]; then
  [[ "$WRONG_ANSWERS_CASE" =~ ^[a-z_]+$ ]] || { echo "$0: WRONG_ANSWERS_CASE must be a case name such as tilted_v_groove, not '$WRONG_ANSWERS_CASE'" >&2; exit 2; }
  "$bin" --gtest_list_tests --gtest_filter="Cases/AccuracyRandom.*/$WRONG_ANSWERS_CASE" | grep -q "/$WRONG_ANSWERS_CASE" \
    || { echo "$0: no AccuracyRandom case named '$WRONG_ANSWERS_CASE' (see $bin --gtest_list_tests)" >&2; exit 2; }
  case_filter="$WRONG_ANSWERS_CASE"
fi
log=$(mktemp)
trap 'rm -f "$log"' EXIT
for s in "${seeds[@]}"; do
  echo "wrong-answers: seed $s ..." >&2
  SEAMTRACK_VISION_VERBOSE=1 SEAMTRACK_VISION_SEED="$s" SEAMTRACK_VISION_FRAMES="$frames" \
    "$bin" --gtest_filter="Cases/AccuracyRandom.*/$case_filter" >> "$log" 2>&1 || true
done
# [frame] case/set/seedS-K-kind status q ... [WRONG]
awk -v seeds="${seeds[*]}" '
  BEGIN { ns = split(seeds, sl, " "); for (i = 1; i <= ns; i++) want["seed" sl[i]] = 1 }
  /^\[frame\] [a-z_-]+\/(clean|noisy|hard)\/seed[0-9]+-[0-9]+-/ {
    split($2, p, "/"); split(p[3], q, "-"); k = q[2] + 0
    if (!(q[1] in want)) next
    key = p[1] " " p[2] " " (k < 48 ? "0-47" : "48+")
    name = $2
    if (name in seen) next
    seen[name] = 1; n[key]++
    if ($0 ~ / WRONG$/) { w[key]++; bad[++nb] = name }
    else if ($3 == "ok") ok[key]++
  }
  END {
    printf "%-16s %-6s %-6s %7s %7s %6s\n", "case", "set", "range", "frames", "ok", "wrong"
    for (key in n) rows[++nr] = key
    for (i = 1; i <= nr; i++) for (j = i + 1; j <= nr; j++) if (rows[j] < rows[i]) { t = rows[i]; rows[i] = rows[j]; rows[j] = t }
    for (i = 1; i <= nr; i++) { split(rows[i], r, " "); printf "%-16s %-6s %-6s %7d %7d %6d\n", r[1], r[2], r[3], n[rows[i]], ok[rows[i]], w[rows[i]]; tw += w[rows[i]] }
    printf "wrong in all: %d\n", tw
    for (i = 1; i <= nb; i++) print "  " bad[i]
  }' "$log"
