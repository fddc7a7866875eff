#!/usr/bin/env bash
# Soak of the sanitized daemon: the ASan + UBSan seamtrackd (asan
# preset) with the sim camera at ROI 512 x 32, the robot-side probe
# (bench/firmware_probe, the shipping build) sending 1,000,000 triggers at
# 1 kHz over loopback. Prints lost, BUSY,
# the latency distribution (the probe's), the daemon's RSS at start (after
# the first 1,000 triggers) and at the end with its samples every 60 s, and
# the daemon's counters; exits 1 on loss, a sanitizer report or RSS growth
# above 1 MiB. The sanitizer reports are checked whatever happened before
# (the daemon gone, the probe failing): every step up to that check tolerates
# failure, and the reports are copied to build/soak-reports/ when there are any.
#
#   bench/firmware-soak.sh                    1,000,000 triggers (17 min)
#   bench/firmware-soak.sh --count 60000      a shorter run (1 min)
#
# Run it in the background, niced, as it loads one CPU for the whole run:
#   nice bench/firmware-soak.sh > soak.log 2>&1 &
# Builds build/asan (seamtrackd) and build/default (firmware_probe) when needed.
# The daemon's threads and the probe's sender run on CPU 0 (SOAK_CPU), so
# that a benchmark on CPU 1 can run beside it.
set -euo pipefail
cd "$(dirname "$0")/.."
count=1000000
rate=1000
while [ $# -gt 0 ]; do
  case "$1" in
    --count) count=$2; shift 2 ;;
    --rate) rate=$2; shift 2 ;;
    -h|--help) sed -n '2,20p' "$0"; exit 0 ;;
    *) echo "firmware-soak.sh: unknown option '$1'" >&2; exit 2 ;;
  esac
done
max_growth_kib=1024  # the target: RSS growth <= 1 MiB over the run
warmup=1000          # triggers before the start RSS is read (first-frame allocations done)

[ -f build/asan/build.ninja ] || cmake --preset asan >/dev/null
cmake --build --preset asan --target seamtrackd -j2 >/dev/null
[ -f build/default/build.ninja ] || cmake --preset default >/dev/null
cmake --build --preset default --target firmware_probe -j2 >/dev/null
daemon=build/asan/firmware/seamtrackd
probe=build/default/bench/firmware_probe
cpu=${SOAK_CPU:-0}

work=$(mktemp -d)
pid=""
trap 'kill "$pid" 2>/dev/null || true; rm -rf "$work"' EXIT
cat > "$work/soak.yaml" <<EOF
sensor_id: soak
sensor_model: $PWD/testdata/sensor.yaml
network: {bind_address: 127.0.0.1, port: 0, allowlist: [127.0.0.1], receive_buffer_bytes: 4194304}
realtime: {policy: warn, trigger_cpu: $cpu, readout_cpu: $cpu, worker_cpu: $cpu, lock_memory: false}
camera:
  backend: sim
  roi: {x: 0, y: 112, width: 512, height: 32}
  exposure_us: 100
  sim: {pace: real, start_latency_us: 20, start_jitter_us: 5, static_content: true}
vision: {joint: butt, stripe_method: gaussian}
EOF

export ASAN_OPTIONS=detect_leaks=1:abort_on_error=0:log_path=$work/asan
export UBSAN_OPTIONS=print_stacktrace=1:log_path=$work/ubsan
"$daemon" --config "$work/soak.yaml" > "$work/daemon.out" 2> "$work/daemon.err" &
pid=$!
for _ in $(seq 1 300); do
  grep -q "listening on" "$work/daemon.out" 2>/dev/null && break
  sleep 0.1
done
addr=$(sed -n 's/^seamtrackd: listening on \([0-9.:]*\).*/\1/p' "$work/daemon.out")
[ -n "$addr" ] || { echo "soak: the daemon did not start" >&2; cat "$work/daemon.err" >&2; exit 2; }
# The daemon's resident size in KiB; 0 when it is gone (the checks below say so).
rss_kib() { awk '/^VmRSS:/ {print $2}' "/proc/$pid/status" 2>/dev/null || echo 0; }

echo "soak: $count triggers at $rate Hz to $daemon at $addr"
"$probe" "$addr" --rate "$rate" --count "$warmup" --priority 50 --cpu "$cpu" > /dev/null || true
rss_start=$(rss_kib)
echo "soak: RSS at start (after $warmup triggers): $rss_start KiB"
( while kill -0 "$pid" 2>/dev/null; do sleep 60; echo "soak: RSS $(rss_kib) KiB at $(date -u +%T)"; done ) &
sampler=$!
probe_rc=0
# The main run's seqs follow the warm-up's (firmware_probe starts at 0xFFFFFF00).
first_seq=$(( (0xFFFFFF00 + warmup) % 4294967296 ))
"$probe" "$addr" --rate "$rate" --count "$count" --priority 50 --cpu "$cpu" \
  --first-seq "$first_seq" || probe_rc=$?
rss_end=$(rss_kib)
kill "$sampler" 2>/dev/null || true
daemon_rc=0
if kill -0 "$pid" 2>/dev/null; then
  kill -TERM "$pid" || true
  wait "$pid" || daemon_rc=$?
else
  wait "$pid" || daemon_rc=$?
  echo "soak: the daemon was gone before the end of the run (exit $daemon_rc)"
  [ "$daemon_rc" -ne 0 ] || daemon_rc=125
fi
echo "soak: RSS at end: $rss_end KiB (growth $((rss_end - rss_start)) KiB)"
echo "soak: the daemon's counters (exit $daemon_rc):"
cat "$work/daemon.out" || true
# Sanitizer reports: the log_path files, and any report that reached stderr.
reports=$( (cat "$work"/asan.* "$work"/ubsan.* 2>/dev/null || true) | wc -l)
stderr_reports=$(grep -c -E "ERROR: (Address|Leak)Sanitizer|runtime error:" "$work/daemon.err" || true)
reports=$((reports + stderr_reports))
if [ "$reports" -gt 0 ]; then
  echo "soak: sanitizer reports:"
  cat "$work"/asan.* "$work"/ubsan.* 2>/dev/null || true
  grep -E -A20 "ERROR: (Address|Leak)Sanitizer|runtime error:" "$work/daemon.err" || true
  mkdir -p build/soak-reports && cp "$work"/asan.* "$work"/ubsan.* "$work/daemon.err" build/soak-reports/ 2>/dev/null || true
fi
echo "soak: sanitizer report lines: $reports"
grep -v "slow result" "$work/daemon.err" | head -20 || true
echo "soak: slow-result log lines: $(grep -c "slow result" "$work/daemon.err" || true)"
rc=0
[ "$probe_rc" -eq 0 ] || { echo "soak: FAIL: the probe reported loss (exit $probe_rc)"; rc=1; }
[ "$reports" -eq 0 ] || { echo "soak: FAIL: sanitizer reports"; rc=1; }
[ "$daemon_rc" -eq 0 ] || { echo "soak: FAIL: the daemon exited with $daemon_rc"; rc=1; }
[ "$rss_end" -gt 0 ] || { echo "soak: FAIL: no RSS at the end (the daemon was gone)"; rc=1; }
[ $((rss_end - rss_start)) -le "$max_growth_kib" ] || { echo "soak: FAIL: RSS grew by more than $max_growth_kib KiB"; rc=1; }
exit $rc
