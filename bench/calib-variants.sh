#!/usr/bin/env bash
# The hand-eye accuracy runs that calib/README.md argues from: pose-set
# designs (--wide), noise models (--fk), sphere features, the pose-based
# gain over PARK, the bounds at more poses, the noise check with a wrong
# stated noise, and the errors-in-variables ablation.
#   bench/calib-variants.sh [BUILD_DIR]     (default build/default; about 3 min)
set -euo pipefail
cd "$(dirname "$0")/.."
ca=${1:-build/default}/bench/calib_accuracy
[ -x "$ca" ] || { echo "calib-variants.sh: $ca not built (cmake --build --preset default --target calib_accuracy)" >&2; exit 2; }
run() { echo "== calib_accuracy $*"; "$ca" "$@"; }
run --wide --point-only --trials 100
run --fk --point-only --trials 100
run --wide --fk --point-only --trials 100
run --sphere --point-only --trials 100
run --board-only --trials 300
run --board-only --trials 300 --fk
run --board-only --trials 100 --outliers 0
run --wide --point-only --bound-only --poses 40 --outliers 0
run --wide --fk --point-only --bound-only --poses 60 --outliers 0
run --wide --point-only --bound-only --joint-deg 0
run --point-only --trials 100 --stated-noise 0.5
run --point-only --trials 100 --stated-noise 2
run --board-only --trials 30 --stated-noise 0.5
run --board-only --trials 30 --stated-noise 2
run --point-only --trials 100 --exact-poses --no-robust --outliers 0
run --board-only --trials 100 --exact-poses --no-robust --outliers 0
