#!/usr/bin/env bash
# Installs the dependencies, builds the shipping configuration and runs the
# main job: `seamtrack demo --udp`, seamtrackd (simulated camera, real vision)
# and the simulated robot as separate processes over loopback UDP, calibrating
# the delays and then teaching an S-curved seam at 250 mm/s with both
# synchronisation modes side by side (demo_out/seam.csv, demo_out/seam.png).
# Extra arguments replace the job's: they go to seamtrack.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=$(nproc 2>/dev/null || echo 2)
toolchain/install-deps.sh
cmake --preset default >/dev/null
cmake --build --preset default -j "$jobs"
if [ $# -gt 0 ]; then
  exec build/default/cli/seamtrack "$@"
fi
build/default/cli/seamtrack sensor check testdata/sensor.yaml
# demo_out is the main job's own folder: each run replaces it (--force).
exec build/default/cli/seamtrack demo --udp --out demo_out --force
