#!/usr/bin/env bash
# Runs the accuracy suites and the benchmarks and writes bench/RESULTS.md:
# every figure with its target, the command that measured it, the commit, the
# date and the host. Google Benchmark's JSON goes beside it, in
# bench/results/ (with the full log of every command).
#
#   bench/report.sh              the figures, about 15 minutes on 2 cores
#   bench/report.sh --full       also the long runs: 100,000 triggers under
#                                load instead of 10,000, the ASan soak (1,000,000
#                                triggers) and the UDP demo (about 45 min more)
#   bench/report.sh --build DIR  use the build in DIR (default build/default)
#   bench/report.sh --from-logs  run nothing: lay RESULTS.md out again from
#                                the logs and records of the last run in
#                                bench/results/ (after a change to this
#                                script's tables; the figures, commit, date
#                                and host stay those of that run)
#
# Builds what it runs (RelWithDebInfo, the shipping build) in the build folder.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
build=build/default
full=0
from_logs=0
while [ $# -gt 0 ]; do
  case "$1" in
    --full) full=1; shift ;;
    --build) build=$2; shift 2 ;;
    --from-logs) from_logs=1; shift ;;
    -h|--help) sed -n '2,17p' "$0"; exit 0 ;;
    *) echo "report.sh: unknown option '$1' (try --help)" >&2; exit 2 ;;
  esac
done

out=bench/RESULTS.md
res=bench/results
mkdir -p "$res"
if [ $from_logs = 1 ]; then
  # The run's record: commit, date, host, load, full (written by a run, below).
  [ -f "$res/run.meta" ] || { echo "report.sh: no $res/run.meta: run bench/report.sh first" >&2; exit 2; }
  # shellcheck source=/dev/null
  . "$res/run.meta"
else
  [ -f "$build/build.ninja" ] || cmake --preset default -B "$build" >/dev/null
  cmake --build "$build" -j "$(nproc)" --target vision_tests firmware_tests vision_bench firmware_latency \
    calib_accuracy render_bench live_view_latency trajectory_sim seamtrack seamtrackd >/dev/null
  for t in firmware_load; do
    if cmake --build "$build" --target help | grep -q "^$t:"; then cmake --build "$build" --target "$t" >/dev/null; fi
  done
  commit=$(git rev-parse --short HEAD)$(git diff --quiet HEAD -- . ':!bench/RESULTS.md' ':!bench/results' || echo "+changes")
  cpu=$(lscpu 2>/dev/null | sed -n 's/^Model name:[[:space:]]*//p' | head -1)
  host="${cpu:-unknown CPU}, $(nproc) cores, $(free -g | awk '/^Mem:/{print $2}') GiB"
  run_date=$(date -u '+%Y-%m-%d %H:%M UTC')
  run_day=$(date -u '+%Y-%m-%d')
  run_load=$(cut -d' ' -f1-3 /proc/loadavg)
  printf 'commit=%q\nhost=%q\nrun_date=%q\nrun_day=%q\nrun_load=%q\nfull=%q\n' \
    "$commit" "$host" "$run_date" "$run_day" "$run_load" "$full" >"$res/run.meta"
fi
pin=()
if command -v taskset >/dev/null; then pin=(taskset -c "${SEAMTRACK_BENCH_CPU:-1}"); fi

tmp=$(mktemp)
trap 'rm -f "$tmp"' EXIT
{
  echo "# Measured figures"
  echo
  echo "Written by \`bench/report.sh$([ $full = 1 ] && echo ' --full')\`; do not edit by hand."
  echo
  echo "| | |"
  echo "|---|---|"
  echo "| commit | \`$commit\` |"
  echo "| date | $run_date |"
  echo "| host | $host |"
  echo "| load at start | $run_load |"
  echo
  echo "Speed figures are CPU time on a shared machine; ratios are taken in the same run."
} >"$tmp"

# section NAME TITLE TARGETS PATTERN -- COMMAND...
# Runs COMMAND (its log in bench/results/NAME.log), then writes TITLE, the
# targets table (rows "figure|target" separated by ';'), the command, and the
# first log lines that match PATTERN (an extended regex; SECTION_LINES of
# them, 10 unless set).
section() {
  local name=$1 title=$2 targets=$3 pattern=$4
  shift 5
  local log=$res/$name.log
  echo "report: $title ..." >&2
  local secs rc
  if [ $from_logs = 1 ]; then
    read -r secs rc <"$res/$name.meta" || { echo "report.sh: no $res/$name.meta" >&2; exit 2; }
  else
    local start
    start=$(date +%s)
    set +e
    "$@" >"$log" 2>&1
    rc=$?
    set -e
    secs=$(($(date +%s) - start))
    echo "$secs $rc" >"$res/$name.meta"
  fi
  {
    echo
    echo "## $title"
    echo
    echo "Command: \`${*#$root/}\` ($secs s, exit $rc). Below: the first lines of its log that hold figures; the whole log: [results/$name.log](results/$name.log)."
    echo
    echo "| figure | target |"
    echo "|---|---|"
    local IFS=';'
    for row in $targets; do echo "| ${row%%|*} | ${row#*|} |"; done
    echo
    echo '```'
    grep -E "$pattern" "$log" | sed "s#$root/##g" | awk '!seen[$0]++' | head -"${SECTION_LINES:-10}" || true
    echo '```'
  } >>"$tmp"
}

vt=$build/tests/vision/vision_tests
SECTION_LINES=4 section vision_accuracy "Vision accuracy, committed seed (in sample)" \
  "stripe centre RMS, clean|0.05 px;seam point RMS (worse of y, z), clean and noisy|10 um;seam point RMS, hard|25 um;alpha RMS clean and noisy / hard|0.1 / 0.3 deg;ok but more than 0.1 mm off|0" \
  '^\[accuracy-stripe-floor\] .* gaussian |^\[accuracy\] (noisy without speckle|speckle only)[^:]*, gaussian:' -- \
  "$vt" --gtest_filter='*Accuracy*:ButtTilt*'
SECTION_LINES=4 section vision_accuracy_oos "Vision accuracy, other frames and seeds (out of sample)" \
  "the same figures|the same targets" \
  '^\[accuracy-stripe-floor\] .* gaussian |^\[accuracy\] (noisy without speckle|speckle only)[^:]*, gaussian:' -- \
  env SEAMTRACK_VISION_SEED=21 SEAMTRACK_VISION_FRAMES=72 SEAMTRACK_VISION_FIRST_FRAME=400 \
  "$vt" --gtest_filter='JointsAndMethods/Accuracy*:Cases/AccuracyRandom.*:ButtTilt*'
accuracy_table() {  # accuracy_table IN_LOG OUT_LOG: one row per joint, preset and method
  {
    echo
    echo "### Per joint, preset and method, in sample beside out of sample"
    echo
    echo "From the \`[accuracy]\` lines of the two logs above. ok: of the frames with a measurable seam; wrong: ok but more"
    echo "than 0.1 mm off; flagged ok: ok on a frame whose truth flags a dropout at the seam."
    echo
    echo "| joint | preset | method | in sample: ok | seam RMS y / z um | wrong, flagged ok | out of sample: ok | seam RMS y / z um | wrong, flagged ok |"
    echo "|---|---|---|---|---|---|---|---|---|"
    awk '
      function row(line,   a, key, ok, y, z, w, f) {
        split(line, a, " ")
        key = a[2] " | " a[3] " | " a[4]
        match(line, /\| ok [0-9]+\/[0-9]+/); ok = substr(line, RSTART + 5, RLENGTH - 5)
        match(line, /seam rms y [0-9.]+ z [0-9.]+/); split(substr(line, RSTART, RLENGTH), b, " "); y = b[4]; z = b[6]
        match(line, /wrong [0-9]+/); w = substr(line, RSTART + 6, RLENGTH - 6)
        match(line, /reported ok [0-9]+/); f = substr(line, RSTART + 12, RLENGTH - 12)
        if (ok ~ /^0\//) { y = "-"; z = "-" }
        return key SUBSEP ok " | " y " / " z " | " w ", " f
      }
      /^\[accuracy\] [a-z_]+ +(clean|noisy|hard) +[a-z]+ +frames/ {
        split(row($0), r, SUBSEP)
        if (FILENAME == ARGV[1]) { if (!(r[1] in ins)) { order[++n] = r[1]; ins[r[1]] = r[2] } }
        else if (!(r[1] in outs)) outs[r[1]] = r[2]
      }
      END { for (i = 1; i <= n; i++) printf "| %s | %s | %s |\n", order[i], ins[order[i]], (order[i] in outs ? outs[order[i]] : "- | - | -") }
    ' "$1" "$2"
  } >>"$tmp"
}
accuracy_table "$res/vision_accuracy.log" "$res/vision_accuracy_oos.log"
section stripe_clipped "Saturated stripes: the censored Gaussian fit against the flank fit and Steger" \
  "gaussian (censored) held-out rms within 2 px|at most Steger's" \
  '^\[stripe-clipped\]' -- \
  "$vt" --gtest_filter='*Clipped*'
SECTION_LINES=12 section vision_seeds_butt "Vision accuracy, tilted butt and pure steps, seeds 20-23" \
  "tilted butt (<= 25 deg), clean and noisy|>= 95 % ok, RMS 10 um, max 30 um;tilted butt, hard|>= 60 % ok, RMS 25 um;pure steps|gap <= 0.02 mm, RMS 10 um;ok but more than 0.1 mm off|0;census (hard: right in one frame, undecidable in one frame by a dropout beside the gap) and shadow bound (clean, noisy: ok frames undecidable by the nearer plate's shadow, off by up to gap/2), the \`[accuracy-butt-census]\` and \`[accuracy-butt-shadow]\` lines of the log|vision/doc/census.md, max over the decidable 30 um" \
  '^\[accuracy-butt\] tilted (clean|noisy|hard) seed [0-9]+: ok' -- \
  bash -c 'for s in 20 21 22 23; do SEAMTRACK_VISION_SEED=$s "$0" --gtest_filter="ButtTilt*"; done' "$vt"
SECTION_LINES=4 section tracking_hard "Hard tilted butt seams as the daemon tracks them (gap_prior on), seeds 20-23" \
  "tracking: hard butt, ok|>= 60 %, RMS 25 um;ok but more than 0.1 mm off, or ok where the truth flags the frame (tracking, alone)|0" \
  '^\[tracking-hard\] tracking all seed' -- \
  bash -c 'for s in 20 21 22 23; do SEAMTRACK_VISION_SEED=$s "$0" --gtest_filter="TrackingHard.*"; done' "$build/tests/firmware/firmware_tests"
SECTION_LINES=4 section vision_seeds_vgroove "Vision accuracy, steep V-grooves (tilted up to 25 deg), seeds 21-23 beside seed 20" \
  "V-groove noisy and hard|>= 95 % ok;ok but more than 0.1 mm off, or ok where the truth flags the frame|0;census: what one frame, and its extracted profile, can decide (\`[accuracy-vgroove-census]\` lines of the log, every seed's figures there too)|vision/doc/census.md" \
  '^\[vgroove-steep\] tilted .*spread_lines off' -- \
  bash -c 'for s in 21 22 23; do SEAMTRACK_VISION_SEED=$s "$0" --gtest_filter="VGrooveSteep.*"; done' "$vt"
SECTION_LINES=1 section vision_xrender "Vision accuracy on scenes of an independent renderer (tests/vision/xrender.cpp)" \
  "its flat plate against the analytic projection|0.02 px;ok but more than 0.1 mm off, every preset|0;clean: ok (butt, lap, fillet), seam RMS|>= 95 %, 10 um" \
  '^\[xrender\] flat plate' -- \
  bash -c '"$0" --gtest_filter="XRender*:CrossRender*" && SEAMTRACK_VISION_SEED=21 SEAMTRACK_XRENDER_FRAMES=40 "$0" --gtest_filter="CrossRender*"' "$vt"
xrender_table() {  # the [xrender] lines of LOG: seed 20 (in sample) beside seed 21 (out of sample)
  {
    echo
    echo "| joint | preset | seed 20: ok | seam RMS y / z um, max | wrong | seed 21: ok | seam RMS y / z um, max | wrong |"
    echo "|---|---|---|---|---|---|---|---|"
    awk '
      /^\[xrender\] [a-z_]+ [a-z]+ seed [0-9]+: ok/ {
        key = $2 " | " $3; seed = $5; sub(/:$/, "", seed)
        match($0, /ok [0-9]+\/[0-9]+/); ok = substr($0, RSTART + 3, RLENGTH - 3)
        match($0, /RMS y [0-9.]+ z [0-9.]+ um, max [0-9.]+/); split(substr($0, RSTART, RLENGTH), b, " ")
        rms = b[3] " / " b[5] ", " b[8]
        match($0, /wrong [0-9]+/); w = substr($0, RSTART + 6, RLENGTH - 6)
        cell = ok " | " rms " | " w
        if (!(key in seen)) { seen[key] = 1; order[++n] = key }
        if (seed == 20) ins[key] = cell; else outs[key] = cell
      }
      END { for (i = 1; i <= n; i++) printf "| %s | %s | %s |\n", order[i], (order[i] in ins ? ins[order[i]] : "- | - | -"), (order[i] in outs ? outs[order[i]] : "- | - | -") }
    ' "$1"
  } >>"$tmp"
}
xrender_table "$res/vision_xrender.log"
# Silent wrong answers on frames that no suite draws and no development run
# uses (seeds 100-109; development sweeps use seeds below 100).
hunt_seeds=$(seq -s ' ' 100 109)
SECTION_LINES=1 section wrong_answers "Silent wrong answers on frames no suite draws (seeds 100-109, 144 frames a set)" \
  "ok but more than 0.1 mm off, every joint and preset (below: ok and within 0.1 mm / frames, and wrong, per joint and preset over both frame ranges, the wrong frames by name in the log)|0" \
  '^wrong in all' -- \
  bash -c 'bench/wrong-answers.sh "$0" 144 $1' "$build" "$hunt_seeds"
hunt_table() {  # the per-set rows of bench/wrong-answers.sh's LOG: one row per joint
  {
    echo
    echo "| joint | clean: ok / frames | wrong | noisy: ok / frames | wrong | hard: ok / frames | wrong |"
    echo "|---|---|---|---|---|---|---|"
    awk '
      $2 ~ /^(clean|noisy|hard)$/ && $3 ~ /^(0-47|48\+)$/ {
        if (!($1 in seen)) { seen[$1] = 1; order[++n] = $1 }
        fr[$1, $2] += $4; ok[$1, $2] += $5; w[$1, $2] += $6
      }
      END {
        for (i = 1; i <= n; i++) {
          j = order[i]; line = "| " j
          split("clean noisy hard", sets, " ")
          for (k = 1; k <= 3; k++) line = line sprintf(" | %d / %d | %d", ok[j, sets[k]], fr[j, sets[k]], w[j, sets[k]])
          print line " |"
        }
      }
    ' "$1"
  } >>"$tmp"
}
hunt_table "$res/wrong_answers.log"
section vision_bench "Vision speed" \
  "pipeline, gaussian, 512 x 256, frames cycling: median|25 us;p99 / median|<= 2;naive OpenCV baseline / pipeline|>= 30x;Sobel edge-pair baseline / pipeline|>= 8x" \
  '^(==|pipeline |naive|Sobel|memory|cycle|ROI|512x|256x)' -- \
  "${pin[@]}" "$build/bench/vision_bench" --benchmark_repetitions=5 --benchmark_color=false \
  --benchmark_report_aggregates_only=true --benchmark_min_time=0.2 \
  --benchmark_out="$res/vision_bench.json" --benchmark_out_format=json
section firmware_latency "Sensor daemon latency (loopback)" \
  "receive -> start p99, 1 kHz, SCHED_FIFO|50 us;receive -> start max|500 us;lost|0" \
  '^(\| threads|\| SCHED|highest rate)' -- \
  "$build/bench/firmware_latency" --count 20000 --sweep-count 2000
SECTION_LINES=5 section calib_accuracy "Hand-eye calibration" \
  "planned point-based poses, 20|0.03 mm / 0.10 deg, >= 2x random in rotation;planned board poses, 20|0.03 mm / 0.02 deg;true error within 3 sigma|95 %;stated noise 2x wrong: warned|>= 95 %" \
  '(RMS|bound|sigma|coverage|within|warn|==|--)' -- \
  "$build/bench/calib_accuracy" --trials 100
if "$build/bench/calib_accuracy" --help 2>&1 | grep -q -- --plan; then
  SECTION_LINES=8 section calib_plan "Hand-eye calibration, planned poses" \
    "planned point-based poses, 20|0.03 mm / 0.10 deg, >= 2x random in rotation;planned board poses, 20|0.03 mm / 0.02 deg" \
    '(RMS|bound|sigma|coverage|plan|random)' -- \
    "$build/bench/calib_accuracy" --trials 100 --plan
fi
SECTION_LINES=6 section calib_variants "Hand-eye calibration: pose-set designs, noise models and ablations" \
  "achieved RMS / CRLB|about 1 (efficient);within 3 sigma|95 %" \
  '(^== |T_N_S error|achieved RMS / bound)' -- \
  bench/calib-variants.sh "$build"
SECTION_LINES=6 section calib_sets "Intrinsics and laser plane, committed sets and seeded sweeps" \
  "parameters within 3 sigma of the truth|every one;a view of another scene among ten|named and left out" \
  '(sigma|truth|left out|normal|offset|fx|fy|k1|k2|p1|p2|view|==)' -- \
  "$build/bench/calib_accuracy" --sets
section live_view "Live view page latency (30 s, 250 Hz, sim camera)" \
  "first image|1 s;a full page update p99|100 ms" \
  '(first|status|update|p50|p99|max|image)' -- \
  "$build/bench/live_view_latency" --seconds 30
section render_bench "Renderer speed (the sim camera's frame)" \
  "512 x 256 frame with noise, one core (BM_RenderNoisy)|2 ms" \
  '^BM_Render(Clean|Noisy|Hard)_median' -- \
  "${pin[@]}" "$build/bench/render_bench" --benchmark_repetitions=3 --benchmark_color=false \
  --benchmark_report_aggregates_only=true \
  --benchmark_out="$res/render_bench.json" --benchmark_out_format=json
SECTION_LINES=2 section trajectory "Trajectory-based control, in-process closed loop (seeds 1..10)" \
  "teach-unknown, S-curve 10 mm bends, 250 mm/s, 5 % spatter and loss: taught perpendicular RMS|30 um;track-unknown, gentle S: laser max|0.1 mm" \
  '^seed [0-9]+: teach-unknown' -- \
  bench/trajectory-seeds.sh "$build"
load_count=10000
[ $full = 1 ] && load_count=100000
if [ -x "$build/bench/firmware_load" ] && [ -x bench/run-firmware-load.sh ]; then
  section firmware_load "Sensor daemon under a competing load ($load_count triggers, 250 Hz)" \
    "lost|0;queue_overflow|0;acquisition -> RESULT p99.9|5 ms;acquisition -> RESULT max|20 ms (or the machine's own bound: the bare ticker's max);rx -> start p99|50 us" \
    '^(acquisition -> RESULT|lost |machine bound|daemon / machine|rx->start|vision )' -- \
    env BUILD="$build" bench/run-firmware-load.sh --count "$load_count"
fi
if [ $full = 1 ]; then
  section firmware_soak "Sensor daemon soak (ASan + UBSan, 1,000,000 triggers at 1 kHz)" \
    "lost|0;sanitizer reports|0;RSS growth|<= 1 MiB" \
    '(lost|BUSY|busy|RSS|p50|p99|max|sanitizer|exit|overflow)' -- \
    bench/firmware-soak.sh
  demo=$(mktemp -d)
  section demo_udp "The whole system over UDP (seamtrack demo --udp)" \
    "DeltaT from cross-correlation|within 10 us;teach at 250 mm/s, per-frame sync, perpendicular / along RMS|20 / 10 um;fixed delay / per-frame, along|>= 5x" \
    '(DeltaT|d_net|RMS|sent|lost|results|ok|busy|x worse)' -- \
    "$build/cli/seamtrack" demo --udp --out "$demo/out" --quiet
  rm -rf "$demo"
fi

# ---- headline figures: a few lines taken from the logs above, into the top
# of RESULTS.md and into README.md between its "headline" markers ----
first() { grep -m1 -E "$1" "$2" 2>/dev/null || true; }
butt() {  # butt FAMILY SET SEED LOG -> "98.3 % ok, RMS 4.49 um, max 20.72 um, wrong 0"
  first "^\[accuracy-butt\] $1 $2 seed $3: ok" "$4" |
    sed -E 's/.*ok [0-9]+\/[0-9]+ \(([0-9.]+) %.*wrong ([0-9]+), seam RMS ([0-9.]+) um( \([^)]*\))?, max ([0-9.]+) um, gap RMS ([0-9.]+) um.*/\1 % ok, RMS \3 um, max \5 um, gap RMS \6 um, wrong \2/'
}
vgroove() {  # vgroove SET LOG -> "18/20 ok" (gaussian)
  first "^\[accuracy\] v_groove +$1 +gaussian" "$2" | sed -E 's/.*\| ok ([0-9]+)\/([0-9]+) .*/\1 of \2 ok/'
}
benchfig() { first "$1" "$res/vision_bench.log" | sed -E 's/.* ([0-9.]+) (us|x) .*/\1 \2/'; }
oseed=$(sed -n 's/.*SEAMTRACK_VISION_SEED=\([0-9]*\).*/\1/p' "$0" | head -1)
va=$res/vision_accuracy.log
vo=$res/vision_accuracy_oos.log
fifo_p99=$(grep -m1 -E '^\| SCHED_FIFO' "$res/firmware_latency.log" 2>/dev/null | awk -F'|' '{gsub(/ /,"",$7); print $7" us"}')
teach_rms=$(grep '^seed [0-9]*: teach-unknown' "$res/trajectory.log" 2>/dev/null |
  sed -n 's/.*teach-unknown taught perpendicular RMS \([0-9.]*\) um.*/\1/p' | sort -g | tail -1 || true)
laser_max=$(grep '^seed [0-9]*: teach-unknown' "$res/trajectory.log" 2>/dev/null |
  sed -n 's/.*track-unknown laser perpendicular RMS [0-9.]* um, max \([0-9.]*\) um.*/\1/p' | sort -g | tail -1 || true)
plan_fig() {  # plan_fig point|board -> "0.0234 mm / 0.1482 deg, x1.81 random's rotation error"
  awk -v kind="$1-based" '
    index($0, kind) == 1 { on = 1; next }
    on && /^  planned/ { match($0, /\|t\| [0-9.]+ mm, \|rot\| [0-9.]+ deg/); f = substr($0, RSTART, RLENGTH) }
    on && /gain of the plan/ { sub(/.*rotation x/, ""); print f ", " $0 "x better than random in rotation"; exit }
  ' "$res/calib_plan.log" 2>/dev/null | sed -E 's/\|t\| //; s/, \|rot\| / \/ /'
}
hunt_fig() {  # -> "3 wrong; 17021 of 21600 frames ok and within 0.1 mm"
  awk '$2 ~ /^(clean|noisy|hard)$/ && $3 ~ /^(0-47|48\+)$/ { f += $4; o += $5; w += $6 }
       END { if (f > 0) printf "%d wrong; %d of %d frames ok and within 0.1 mm", w, o, f }' "$res/wrong_answers.log" 2>/dev/null
}
point_plan=$(plan_fig point)
board_plan=$(plan_fig board)
headline=$(mktemp)
{
  echo "| figure | measured (vision: committed seed 20) | out of sample (vision: seed ${oseed:-21}) | target |"
  echo "|---|---|---|---|"
  echo "| tilted butt (<= 25 deg), clean | $(butt tilted clean 20 "$va") | $(butt tilted clean "${oseed:-21}" "$vo") | >= 95 % ok, RMS <= 10 um, max <= 30 um |"
  echo "| tilted butt, noisy | $(butt tilted noisy 20 "$va") | $(butt tilted noisy "${oseed:-21}" "$vo") | >= 95 % ok, RMS <= 10 um, max <= 30 um |"
  echo "| tilted butt, hard | $(butt tilted hard 20 "$va") | $(butt tilted hard "${oseed:-21}" "$vo") | >= 60 % ok, RMS <= 25 um |"
  echo "| pure steps, clean | $(butt step clean 20 "$va") | $(butt step clean "${oseed:-21}" "$vo") | gap <= 0.02 mm, RMS <= 10 um |"
  echo "| pure steps, noisy | $(butt step noisy 20 "$va") | $(butt step noisy "${oseed:-21}" "$vo") | gap <= 0.02 mm, RMS <= 10 um |"
  echo "| V-groove noisy / hard (gaussian) | $(vgroove noisy "$va") / $(vgroove hard "$va") | $(vgroove noisy "$vo") / $(vgroove hard "$vo") | >= 95 % ok |"
  echo "| vision, frames cycling: median per frame; naive OpenCV / pipeline; Sobel edge-pair / pipeline | $(benchfig 'pipeline median per frame'); $(benchfig 'naive OpenCV baseline / pipeline'); $(benchfig 'Sobel edge-pair baseline / pipeline') | | <= 25 us; >= 30 x; >= 8 x |"
  echo "| silent wrong answers (ok but over 0.1 mm off) on frames no suite draws: seeds 100-109, 144 frames per set, every joint and preset | | $(hunt_fig) | 0 |"
  echo "| daemon receive -> acquisition start p99, 1 kHz, SCHED_FIFO | ${fifo_p99:-} | | <= 50 us |"
  echo "| teach-unknown worst taught RMS; track-unknown worst laser max (seeds 1..10) | ${teach_rms:+$teach_rms um}; ${laser_max:+$laser_max um} | | <= 30 um; <= 100 um |"
  echo "| hand-eye, 20 planned poses, RMS over 100 trials: point-based; board | ${point_plan:-}; ${board_plan:-} | | 0.03 mm / 0.10 deg, 2x (below the bound: calib/README.md); 0.03 mm / 0.02 deg |"
} >"$headline"
{
  sed -n '1,/^Speed figures are CPU time/p' "$tmp"
  echo
  echo "## Headline figures"
  echo
  cat "$headline"
  sed -n '/^Speed figures are CPU time/,$p' "$tmp" | tail -n +2
} >"$tmp.h" && mv "$tmp.h" "$tmp"
if grep -q '^<!-- headline:begin' README.md; then
  {
    sed -n '1,/^<!-- headline:begin/p' README.md
    echo "Measured at \`$commit\` on $run_day, $host, load ${run_load%% *}:"
    echo
    cat "$headline"
    sed -n '/^<!-- headline:end/,$p' README.md
  } >README.md.new && mv README.md.new README.md
fi
rm -f "$headline"

mv "$tmp" "$out"
trap - EXIT
echo "report: wrote $out" >&2
