#!/bin/bash
# The docs' commands run as written (ctest cli_docs_commands, label cli).
#
# Runs every ```sh block of README.md and the part READMEs, each in a fresh
# scratch folder that holds the checkout's committed data (testdata/,
# robot/, firmware/deploy/, read-only links) and with this build's
# `seamtrack` and `seamtrackd` first on PATH, so a block reads exactly as a
# user types it from the repository's root, and whatever it writes lands in
# the scratch folder, never in the checkout. A block fails the test if any
# of its commands fails (bash -e -o pipefail).
#
# A block that cannot run here (it builds, installs packages, needs a robot
# or a sensor computer) is marked on the line before its fence:
#   <!-- docs-test: skip: the reason -->
# and is listed as skipped with its reason.
# Usage: docs_commands.sh SEAMTRACK SEAMTRACKD SOURCE_DIR
set -u
seamtrack=$1
seamtrackd=$2
src=$3
block_timeout=${SEAMTRACK_DOCS_TIMEOUT:-600}

root=$(mktemp -d "${TMPDIR:-/tmp}/seamtrack_docs.XXXXXX")
trap 'rm -rf "$root"' EXIT
mkdir -p "$root/bin"
ln -s "$seamtrack" "$root/bin/seamtrack"
ln -s "$seamtrackd" "$root/bin/seamtrackd"

docs=(README.md docs/conventions.md docs/method.md docs/sensor-model.md fuzz/README.md
  calib/README.md firmware/README.md robot/README.md vision/README.md
  testdata/README.md toolchain/README.md net/PROTOCOL.md net/wireshark/README.md robot/TRAJECTORY.md
  sim/README.md)

run=0
skipped=0
failed=0
for doc in "${docs[@]}"; do
  [ -f "$src/$doc" ] || continue
  # Split the document into its sh blocks: block_N.sh, and block_N.skip with
  # the reason when the line before the fence marks it.
  rm -rf "$root/blocks"
  mkdir -p "$root/blocks"
  awk -v dir="$root/blocks" '
    /^```sh[[:space:]]*$/ && !inside { inside = 1; n++; file = dir "/block_" n ".sh";
      printf "" > file; if (skip != "") { print skip > (dir "/block_" n ".skip") }
      start[n] = NR; print NR > (dir "/block_" n ".line"); next }
    /^```/ && inside { inside = 0; close(file); skip = ""; next }
    inside { print >> file; next }
    { if (match($0, /<!-- docs-test: skip: .* -->/)) {
        skip = substr($0, RSTART + 22, RLENGTH - 26) } else if ($0 !~ /^[[:space:]]*$/) { skip = "" } }
  ' "$src/$doc"
  for block in $(ls "$root/blocks"/block_*.sh 2>/dev/null | sort -V); do
    base=${block%.sh}
    line=$(cat "$base.line")
    if [ -f "$base.skip" ]; then
      skipped=$((skipped + 1))
      echo "skip $doc:$line: $(cat "$base.skip")"
      continue
    fi
    run=$((run + 1))
    work=$root/work_$run
    mkdir -p "$work/firmware"
    ln -s "$src/testdata" "$work/testdata"
    ln -s "$src/robot" "$work/robot"
    ln -s "$src/firmware/deploy" "$work/firmware/deploy"
    if (cd "$work" && PATH="$root/bin:$PATH" timeout -s KILL "$block_timeout" \
      bash -e -o pipefail "$block" >"$root/out.txt" 2>&1); then
      echo "ok   $doc:$line"
    else
      failed=$((failed + 1))
      echo "FAIL $doc:$line"
      sed 's/^/     | /' "$block"
      tail -20 "$root/out.txt" | sed 's/^/     > /'
    fi
    rm -rf "$work"
  done
done
echo "docs commands: $run blocks run, $failed failed, $skipped skipped (marked)"
[ "$failed" -eq 0 ] && [ "$run" -gt 0 ]
