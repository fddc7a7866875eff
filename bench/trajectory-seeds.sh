#!/usr/bin/env bash
# Runs the in-process closed loop (tests/trajectory/trajectory_sim) for the
# teach-unknown and track-unknown procedures over seeds 1..10, prints each
# run's whole output, then one summary line per seed:
#   seed 3: teach-unknown taught perpendicular RMS 8.6 um, max 60.8 um; track-unknown laser ...
# Exits 1 if any run failed.
#
#   bench/trajectory-seeds.sh [BUILD_DIR]      (default build/default)
set -uo pipefail
build=${1:-build/default}
sim=$build/tests/trajectory/trajectory_sim
[ -x "$sim" ] || { echo "trajectory-seeds.sh: $sim not found (build the trajectory_sim target)" >&2; exit 2; }
rc=0
declare -A teach track
for s in 1 2 3 4 5 6 7 8 9 10; do
  for p in teach-unknown track-unknown; do
    echo "== $p seed $s"
    out=$("$sim" --procedure "$p" --seed "$s" 2>&1) || { rc=1; echo "trajectory-seeds.sh: $p seed $s exited non-zero"; }
    echo "$out"
    if [ "$p" = teach-unknown ]; then
      teach[$s]=$(sed -nE 's/^ *taught seam: .*(perpendicular RMS .*)/\1/p' <<<"$out" | head -1)
    else
      track[$s]=$(sed -nE 's/^ *laser spot while welding: .*(perpendicular RMS .*)/\1/p' <<<"$out" | head -1)
    fi
  done
done
echo
for s in 1 2 3 4 5 6 7 8 9 10; do
  echo "seed $s: teach-unknown taught ${teach[$s]:-(none)}; track-unknown laser ${track[$s]:-(none)}"
done
exit $rc
