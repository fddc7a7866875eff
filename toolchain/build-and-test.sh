#!/usr/bin/env bash
# Installs the dependencies, builds, and runs the whole test suite: the
# shipping build (RelWithDebInfo) and the ASan+UBSan build. This is what CI
# runs (.ci/run). Exits non-zero if anything fails.
#
#   toolchain/build-and-test.sh            everything
#   SEAMTRACK_SKIP_ASAN=1 toolchain/...    only the shipping build's tests
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=$(nproc 2>/dev/null || echo 2)

toolchain/install-deps.sh

echo "== build: default (RelWithDebInfo)"
cmake --preset default >/dev/null
cmake --build --preset default -j "$jobs"
echo "== test: default"
ctest --preset default -j "$jobs" --label-exclude hardware

if [ "${SEAMTRACK_SKIP_ASAN:-0}" != 1 ]; then
  echo "== build: asan (ASan+UBSan)"
  cmake --preset asan >/dev/null
  cmake --build --preset asan -j "$jobs"
  echo "== test: asan"
  ctest --preset asan -j "$jobs" --label-exclude "hardware|no_asan"
fi
