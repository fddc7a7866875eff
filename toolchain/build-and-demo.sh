#!/usr/bin/env bash
# Installs the dependencies, builds the shipping configuration and runs the
# main job: for now, validating the default sensor model and printing its
# figures (seamtrack sensor check). Extra arguments replace the job's.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=$(nproc 2>/dev/null || echo 2)
toolchain/install-deps.sh
cmake --preset default >/dev/null
cmake --build --preset default -j "$jobs"
if [ $# -gt 0 ]; then
  exec build/default/cli/seamtrack "$@"
fi
exec build/default/cli/seamtrack sensor check testdata/sensor.yaml
