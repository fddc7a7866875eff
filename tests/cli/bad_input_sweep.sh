#!/bin/bash
# The bad-input sweep (ctest cli_bad_input_sweep, label cli): every entry
# point of `seamtrack` (sensor check, render, process, probe, demo, schema,
# calib handeye / intrinsics / laser-plane / plan / synth / delay) and
# `seamtrackd` (--check and start-up alike) given a missing, empty, folder,
# corrupt, unknown-key, NaN or out-of-range file of every type it reads and
# conflicting or nonsense options. CI also runs it against the ASan+UBSan
# build (toolchain/build-and-test.sh). Every case must
#   - exit with the code the table promises (2: bad usage or bad input),
#   - print one line on stderr that names what was wrong (a given word),
#   - leave nothing behind (the case runs in an empty folder that must stay
#     empty, and the input folder must be unchanged),
#   - not crash, hang (a timeout per case) or trip a sanitizer.
# Usage: bad_input_sweep.sh SEAMTRACK SEAMTRACKD SOURCE_DIR
set -u
seamtrack=$1
seamtrackd=$2
src=$3
case_timeout=${SEAMTRACK_SWEEP_TIMEOUT:-120}

root=$(mktemp -d "${TMPDIR:-/tmp}/seamtrack_sweep.XXXXXX")
trap 'rm -rf "$root"' EXIT
in=$root/inputs
mkdir -p "$in/a_folder"

# ---- the bad files ----
good_sensor=$src/testdata/sensor.yaml
: >"$in/empty.yaml"
printf '# only a comment\n' >"$in/comments.yaml"
printf 'camera: [unclosed\n  fx: {\n' >"$in/corrupt.yaml"
head -c 512 /dev/urandom >"$in/binary.yaml" 2>/dev/null || printf '\x00\x01\xff' >"$in/binary.yaml"
sed 's/^readout: {full_frame_ms: 3.5, columns: 512, rows: 256}/readot: {full_frame_ms: 10}/' \
  "$good_sensor" >"$in/sensor_unknown_key.yaml"
sed 's/^  fx: 3937.0/  fx: .nan/' "$good_sensor" >"$in/sensor_nan.yaml"
sed 's/^  fx: 3937.0/  fx: 1e300/' "$good_sensor" >"$in/sensor_range.yaml"
sed 's/readout: {full_frame_ms: 3.5/readout: {full_frame_ms: -1/' "$good_sensor" >"$in/sensor_negative.yaml"
sed 's/^  dist: .*/  dist: [0.1, 0.2]/' "$good_sensor" >"$in/sensor_dist.yaml"
printf 'name: s\nworkpiece: {joint: butt, gap_mm: 0.2}\nplacement: {p_S_mm: [0, 0, 0]}\nshine: 3\n' \
  >"$in/scenario_unknown_key.yaml"
printf 'name: s\nworkpiece: {joint: butt, gap_mm: .nan}\nplacement: {p_S_mm: [0, 0, 0]}\n' \
  >"$in/scenario_nan.yaml"
printf 'name: s\nworkpiece: {joint: butt, gap_mm: 0.2}\nplacement: {p_S_mm: [0, 0, 0], alpha_deg: 500}\n' \
  >"$in/scenario_range.yaml"
# Robot scenarios with their relative paths made absolute.
robot_scenario() {
  sed -e "s|\.\./\.\./testdata/|$src/testdata/|" -e "s|\.\./models/|$src/robot/models/|" \
    "$src/robot/scenarios/delay_sine.yaml"
}
robot_scenario | sed 's/^seed: 2/seed: 2\nsede: 3/' >"$in/robot_unknown_key.yaml"
robot_scenario | sed 's/^measurement_noise_mm: 0.003/measurement_noise_mm: .nan/' >"$in/robot_nan.yaml"
robot_scenario | sed "s|^sensor_model: .*|sensor_model: $in/sensor_range.yaml|" >"$in/robot_bad_sensor.yaml"
printf 't_ns,lateral_mm\n1,0.5\n2,nan\n' >"$in/robot.csv"
printf 't_send_ns,seam_offset_ns,y_mm\n1,2,0.1\n' >"$in/sensor.csv"
printf 'wrong,header\n1,2\n' >"$in/wrong_header.csv"
# Daemon configs: one bad key each, the rest as the test configs.
daemon_config() {
  cat <<EOF
sensor_model: $good_sensor
network: {bind_address: 127.0.0.1, port: 0, allowlist: [127.0.0.1], timestamps: software}
realtime: {policy: off, lock_memory: false}
camera:
  backend: sim
  sim: {pace: virtual}
EOF
}
daemon_config | sed 's/^realtime: .*/realtime: {policy: fatal, lock_memory: false, worker_cpu: 999}/' \
  >"$in/daemon_cpu.yaml"
daemon_config | sed 's/^network: {/network: {interface: seamtrack_no_such_nic0, /' \
  >"$in/daemon_interface.yaml"
daemon_config | sed "s|^sensor_model: .*|sensor_model: $in/sensor_unknown_key.yaml|" \
  >"$in/daemon_sensor.yaml"
mkdir -p "$in/replay_rgb"
daemon_config | sed -e 's/^  backend: sim/  backend: replay/' \
  -e "s|^  sim: {pace: virtual}|  replay: {folder: $in/replay_rgb}|" >"$in/daemon_replay.yaml"
printf 'not a png' >"$in/replay_rgb/000.png"
daemon_config | sed 's/^camera:/camera:\n  exposur_us: 100/' >"$in/daemon_unknown_key.yaml"

# Calibration sets and views (the committed ones, one bad key each; paths
# made absolute so that the copies read the committed images).
calib=$src/testdata/calib
sed 's/^sensor_noise_mm: 0.02/sensor_noise_mm: 0.02\nsensor_nois_mm: 0.03/' \
  "$calib/point_handeye.yaml" >"$in/handeye_unknown_key.yaml"
sed '0,/p_S_mm: \[0, [-0-9.]*,/s//p_S_mm: [0, .nan,/' "$calib/point_handeye.yaml" \
  >"$in/handeye_nan.yaml"
sed 's/^sensor_noise_mm: 0.02/sensor_noise_mm: -0.02/' "$calib/point_handeye.yaml" \
  >"$in/handeye_negative.yaml"
sed '0,/T_B_N: {t_mm: \[[-0-9.]*,/s//T_B_N: {t_mm: [1e300,/' "$calib/point_handeye.yaml" \
  >"$in/handeye_range.yaml"
sed '0,/p_S_mm: \[0, [-0-9.]*,/s//p_S_mm: [0, 1e300,/' "$calib/point_handeye.yaml" \
  >"$in/handeye_point_range.yaml"
sed '0,/    p_S_mm:/s//    p_S_mn:/' "$calib/point_handeye.yaml" >"$in/handeye_obs_key.yaml"
sed "s|^sensor: .*|sensor: $in/sensor_range.yaml|" "$calib/board_handeye.yaml" \
  >"$in/handeye_bad_sensor.yaml"
sed 's/^kind: point/kind: pointy/' "$calib/point_handeye.yaml" >"$in/handeye_kind.yaml"
sed 's/^  outliers:/  outlier:/' "$calib/point_handeye.yaml" >"$in/handeye_truth_key.yaml"
sed 's/^kind: point/kind: point\nboard: {cols: 7, rows: 4, square_mm: 1}/' \
  "$calib/point_handeye.yaml" >"$in/handeye_board_key.yaml"
sed '0,/    p_S_mm:/s//    side: 1\n    p_S_mm:/' "$calib/point_handeye.yaml" >"$in/handeye_side.yaml"
sed -e "s|^sensor: .*|sensor: $calib/../sensor.yaml|" -e 's/square_mm: 1}/square_mm: 1e300}/' \
  "$calib/board_handeye.yaml" >"$in/handeye_square_range.yaml"
views() { sed "s|image: plate_|image: $calib/laser_plane/plate_|" "$calib/laser_plane/views.yaml"; }
views | sed '0,/    image: /s//    imag: /' >"$in/views_unknown_key.yaml"
views | sed '0,/t_mm: \[0, [-0-9.]*,/s//t_mm: [0, .nan,/' >"$in/views_nan.yaml"
views | sed '0,/t_mm: \[0, [-0-9.]*,/s//t_mm: [0, 1e300,/' >"$in/views_range.yaml"
views | sed '0,/plate_00.png/s//plate_99.png/' >"$in/views_missing_image.yaml"
views | sed 's/d_mm: 0.05}/d: 0.05}/' >"$in/views_truth_key.yaml"
printf 'not a png' >"$in/not_a_png.png"
views | sed "0,/image: .*plate_00.png/s||image: $in/not_a_png.png|" >"$in/views_corrupt_image.yaml"
printf 'views:\n  - T_S_P: {t_mm: [0, 0, 0], q_wxyz: [1, 0, 0, 0]}\n    stripe_px: [[1, 1e9]]\n' \
  >"$in/views_pixel_range.yaml"
printf 'T_N_S: {t_mm: [55, -8, 185], q_wxyz: [0.6945, 0.0681, -0.0173, 0.7161]}\n' >"$in/tool.yaml"
printf 'T_N_S: {t_mm: [55, .nan, 185], q_wxyz: [0.6945, 0.0681, -0.0173, 0.7161]}\n' \
  >"$in/tool_nan.yaml"
sed 's/^name: staubli_rx160/name: staubli_rx160\nnmae: x/' "$src/robot/models/staubli_rx160.yaml" \
  >"$in/robot_model_unknown_key.yaml"
printf 'kind: handeye_result\n' >"$in/not_a_plan.yaml"
printf 't_send_ns,seam_offset_ns,y_mm\n1,2,nan\n' >"$in/sensor_nan.csv"
printf 't_ns,lateral_mm\n1,0.5\n2,0.6\n' >"$in/good_robot.csv"
daemon_config >"$in/daemon_good.yaml"
daemon_config | sed 's/port: 0,/port: 70000,/' >"$in/daemon_port_range.yaml"
daemon_config | sed 's/port: 0,/port: .nan,/' >"$in/daemon_port_nan.yaml"
daemon_config | sed 's/^  backend: sim/  backend: foo/' >"$in/daemon_backend.yaml"
daemon_config | sed -e 's/^  backend: sim/  backend: replay/' \
  -e "s|^  sim: {pace: virtual}|  replay: {folder: $in/no_such_folder}|" >"$in/daemon_replay_missing.yaml"

snapshot() { (cd "$in" && find . | LC_ALL=C sort); }
before=$(snapshot)

cases=0
failed=0
sweep() {
  # sweep NAME CODE WORD -- COMMAND...
  local name=$1 want=$2 word=$3
  shift 4
  cases=$((cases + 1))
  local dir=$root/run_$cases
  mkdir -p "$dir"
  local rc
  (cd "$dir" && timeout -s KILL "$case_timeout" "$@" >"$root/out.txt" 2>"$root/err.txt" </dev/null)
  rc=$?
  local problem=""
  if [ "$rc" -eq 137 ]; then problem="hung (killed after ${case_timeout} s)"; fi
  if [ -z "$problem" ] && [ "$rc" -ne "$want" ]; then problem="exit $rc, expected $want"; fi
  local lines
  lines=$(grep -c . "$root/err.txt")
  if [ -z "$problem" ] && [ "$want" -eq 2 ] && [ "$lines" -ne 1 ]; then
    problem="$lines lines on stderr, expected one"
  fi
  if [ -z "$problem" ] && ! grep -qiF -- "$word" "$root/err.txt"; then
    problem="stderr does not name '$word'"
  fi
  if grep -qE 'AddressSanitizer|LeakSanitizer|runtime error:|Segmentation|terminate called' \
    "$root/err.txt"; then
    problem="crash or sanitizer report"
  fi
  local left
  left=$(cd "$dir" && find . -mindepth 1 | head -5 | tr '\n' ' ')
  if [ -z "$problem" ] && [ -n "$left" ]; then problem="left behind: $left"; fi
  if [ -z "$problem" ] && [ "$(snapshot)" != "$before" ]; then problem="changed the input folder"; fi
  if [ -n "$problem" ]; then
    failed=$((failed + 1))
    echo "FAIL $name: $problem"
    echo "     command: $*"
    sed 's/^/     stderr: /' "$root/err.txt" | head -5
  else
    echo "ok   $name (exit $rc): $(head -1 "$root/err.txt" | cut -c1-160)"
  fi
  rm -rf "$dir"
}

st=$seamtrack
images=$src/testdata/images/butt_clean

# ---- files given to every subcommand that reads a sensor model ----
for f in missing.yaml empty.yaml comments.yaml a_folder corrupt.yaml binary.yaml \
  sensor_unknown_key.yaml sensor_nan.yaml sensor_range.yaml sensor_negative.yaml sensor_dist.yaml; do
  case $f in
    missing.yaml | empty.yaml | comments.yaml | a_folder | corrupt.yaml | binary.yaml) word=$f ;;
    sensor_unknown_key.yaml) word=readot ;;
    sensor_dist.yaml) word=camera.dist ;;
    sensor_negative.yaml) word=full_frame_ms ;;
    *) word=camera.fx ;;
  esac
  sweep "sensor check $f" 2 "$word" -- "$st" sensor check "$in/$f"
  sweep "process --sensor $f" 2 "$word" -- "$st" process --sensor "$in/$f" --overlay ov \
    --stripe-csv s.csv "$images"
  sweep "render --sensor $f" 2 "$word" -- "$st" render --sensor "$in/$f" --joint butt --out out
  sweep "calib intrinsics --sensor $f" 2 "$word" -- "$st" calib intrinsics --sensor "$in/$f" \
    -o out.yaml "$calib"/intrinsics/board_0*.png
  sweep "calib laser-plane --sensor $f" 2 "$word" -- "$st" calib laser-plane --sensor "$in/$f" \
    -o out.yaml "$calib/laser_plane/views.yaml"
  sweep "calib plan --sensor $f" 2 "$word" -- "$st" calib plan --sensor "$in/$f" \
    --tool "$in/tool.yaml" --feature-mm 750,120,250 -o plan.yaml
  sweep "calib synth board --sensor $f" 2 "$word" -- "$st" calib synth board --sensor "$in/$f" \
    --out out
done

# ---- render scenarios ----
for f in missing.yaml empty.yaml a_folder corrupt.yaml scenario_unknown_key.yaml scenario_nan.yaml \
  scenario_range.yaml; do
  case $f in
    scenario_unknown_key.yaml) word=shine ;;
    scenario_nan.yaml) word=gap_mm ;;
    scenario_range.yaml) word=alpha_deg ;;
    *) word=$f ;;
  esac
  sweep "render --scenario $f" 2 "$word" -- "$st" render --sensor "$good_sensor" \
    --scenario "$in/$f" --out out
done

# ---- robot scenarios ----
for f in missing.yaml empty.yaml a_folder corrupt.yaml robot_unknown_key.yaml robot_nan.yaml \
  robot_bad_sensor.yaml; do
  case $f in
    robot_unknown_key.yaml) word=sede ;;
    robot_nan.yaml) word=measurement_noise_mm ;;
    robot_bad_sensor.yaml) word=camera.fx ;;
    *) word=$f ;;
  esac
  sweep "calib delay --simulate --scenario $f" 2 "$word" -- "$st" calib delay --simulate \
    --scenario "$in/$f" --write-csv csv
  sweep "demo --scenario $f" 2 "$word" -- "$st" demo --camera ideal --scenario "$in/$f" --out out
done

# ---- hand-eye sets ----
for f in missing.yaml empty.yaml comments.yaml a_folder corrupt.yaml binary.yaml \
  handeye_unknown_key.yaml handeye_nan.yaml handeye_negative.yaml handeye_range.yaml \
  handeye_point_range.yaml handeye_obs_key.yaml handeye_bad_sensor.yaml handeye_kind.yaml \
  handeye_truth_key.yaml handeye_board_key.yaml handeye_side.yaml handeye_square_range.yaml; do
  case $f in
    handeye_unknown_key.yaml) word=sensor_nois_mm ;;
    handeye_nan.yaml) word="p_S_mm[1]" ;;
    handeye_negative.yaml) word=sensor_noise_mm ;;
    handeye_range.yaml) word=T_B_N.t_mm ;;
    handeye_point_range.yaml) word=p_S_mm ;;
    handeye_obs_key.yaml) word=p_S_mn ;;
    handeye_bad_sensor.yaml) word=camera.fx ;;
    handeye_kind.yaml) word=pointy ;;
    handeye_truth_key.yaml) word=truth.outlier ;;
    handeye_board_key.yaml) word="board: unknown key" ;;
    handeye_side.yaml) word="observations[0].side" ;;
    handeye_square_range.yaml) word=board.square_mm ;;
    *) word=$f ;;
  esac
  sweep "calib handeye $f" 2 "$word" -- "$st" calib handeye "$in/$f" -o r.yaml
done
sweep "calib handeye -o a folder" 2 "--output" -- "$st" calib handeye "$calib/point_handeye.yaml" \
  -o "$in/a_folder"
sweep "calib handeye --png in no folder" 2 "--png" -- "$st" calib handeye \
  "$calib/point_handeye.yaml" -o r.yaml --png "$in/no_such_folder/r.png"

# ---- laser-plane views ----
for f in missing.yaml empty.yaml a_folder corrupt.yaml views_unknown_key.yaml views_nan.yaml \
  views_range.yaml views_missing_image.yaml views_corrupt_image.yaml views_pixel_range.yaml \
  views_truth_key.yaml; do
  case $f in
    views_unknown_key.yaml) word=imag ;;
    views_nan.yaml) word=T_S_P.t_mm ;;
    views_range.yaml) word=T_S_P.t_mm ;;
    views_missing_image.yaml) word=plate_99.png ;;
    views_corrupt_image.yaml) word=not_a_png.png ;;
    views_pixel_range.yaml) word="stripe_px[0]" ;;
    views_truth_key.yaml) word=truth.d ;;
    *) word=$f ;;
  esac
  sweep "calib laser-plane $f" 2 "$word" -- "$st" calib laser-plane --sensor "$good_sensor" \
    "$in/$f" -o out.yaml
done

# ---- intrinsics images and board ----
for f in missing.png a_folder not_a_png.png; do
  sweep "calib intrinsics image $f" 2 "$f" -- "$st" calib intrinsics --sensor "$good_sensor" \
    -o out.yaml "$calib/intrinsics/board_00.png" "$in/$f"
done
for o in "--square-mm nan" "--square-mm 0" "--square-mm 1e300" "--cols 1" "--rows 100000"; do
  # shellcheck disable=SC2086
  sweep "calib intrinsics $o" 2 "${o%% *}" -- "$st" calib intrinsics --sensor "$good_sensor" \
    $o -o out.yaml "$calib"/intrinsics/board_0*.png
done

# ---- pose plans ----
plan=("$st" calib plan --sensor "$good_sensor" -o plan.yaml)
for f in missing.yaml empty.yaml a_folder corrupt.yaml tool_nan.yaml; do
  case $f in tool_nan.yaml) word=T_N_S.t_mm ;; *) word=$f ;; esac
  sweep "calib plan --tool $f" 2 "$word" -- "${plan[@]}" --tool "$in/$f" --feature-mm 750,120,250
done
for f in missing.yaml a_folder corrupt.yaml robot_model_unknown_key.yaml tool.yaml; do
  case $f in robot_model_unknown_key.yaml) word=nmae ;; tool.yaml) word=T_N_S ;; *) word=$f ;; esac
  sweep "calib plan --robot-model $f" 2 "$word" -- "${plan[@]}" --tool "$in/tool.yaml" \
    --feature-mm 750,120,250 --robot-model "$in/$f"
done
while IFS='|' read -r opts word; do
  # shellcheck disable=SC2086
  sweep "calib plan $opts" 2 "$word" -- "${plan[@]}" --tool "$in/tool.yaml" $opts
done <<'CASES'
--feature-mm nan,120,250|--feature-mm
--feature-mm 1e300,120,250|--feature-mm
--feature-mm 750,120|point plans need --feature-mm
--feature-mm 750,120,250 --poses 0|--poses
--feature-mm 750,120,250 --poses 5|--poses
--feature-mm 750,120,250 --candidates 10|--candidates
--feature-mm 750,120,250 --tilt-min nan|--tilt-min
--feature-mm 750,120,250 --tilt-min 50 --tilt-max 10|--tilt-max
--feature-mm 750,120,250 --turn-max -1|--turn-max
--feature-mm 750,120,250 --min-distance-mm nan|--min-distance-mm
--feature-mm 750,120,250 --sensor-noise-mm nan|--sensor-noise-mm
--feature-mm 750,120,250 --flange-noise-mm -1|--flange-noise-mm
--feature-mm 750,120,250 --flange-box 0,0,0,nan,1,1|--flange-box
--feature-mm 750,120,250 --part-normal 0,0,0|--part-normal
--feature-mm 750,120,250 --criterion X|--criterion
--feature-mm 750,120,250 --method foo|--method
--feature-mm 750,120,250 --board-mm 1,2,3|--board-mm needs --method board
--feature-mm 750,120,250 --pixel-noise-px 0.2|--pixel-noise-px needs --method board
--feature-mm 750,120,250 --joint-noise-deg 0.1|--joint-noise-deg needs --robot-model
--method board --feature-mm 750,120,250 --board-mm 1,2,3 --board-q 1,0,0,0|--feature-mm conflicts with --method board
CASES
sweep "calib plan --robot-model with --flange-noise-deg" 2 \
  "--flange-noise-deg conflicts with --robot-model" -- "${plan[@]}" --tool "$in/tool.yaml" \
  --feature-mm 750,120,250 --robot-model "$src/robot/models/staubli_rx160.yaml" \
  --flange-noise-deg 0.1
sweep "calib plan -o a folder" 2 "a_folder" -- "$st" calib plan --sensor "$good_sensor" \
  --tool "$in/tool.yaml" --feature-mm 750,120,250 --poses 6 --candidates 200 -o "$in/a_folder"

# ---- synthetic sets ----
while IFS='|' read -r opts word; do
  # shellcheck disable=SC2086
  sweep "calib synth $opts" 2 "$word" -- "$st" calib synth $opts
done <<CASES
foo --out out|foo
point --poses 0 --out out|--poses
point --poses 100000000 --out out|--poses
point --outliers -1 --out out|--outliers
point --outliers 100 --out out|--outliers
point --sensor $good_sensor --out out|--sensor conflicts
board --out out|--sensor
laser-plane --out out|--sensor
sphere --plan $in/tool.yaml --out out|--plan
point --plan $in/missing.yaml --out out|missing.yaml
point --plan $in/a_folder --out out|a_folder
point --plan $in/corrupt.yaml --out out|corrupt.yaml
point --plan $in/not_a_plan.yaml --out out|kind
point --plan $in/not_a_plan.yaml --poses 10 --out out|--poses conflicts with --plan
point --out $in/empty.yaml|--out
CASES

# ---- CSVs ----
for f in missing.yaml empty.yaml a_folder robot.csv wrong_header.csv; do
  case $f in
    robot.csv) word=nan ;;
    wrong_header.csv) word=header ;;
    *) word=$f ;;
  esac
  sweep "calib delay --robot $f" 2 "$word" -- "$st" calib delay --robot "$in/$f" \
    --sensor "$in/sensor.csv"
done
for f in missing.yaml empty.yaml a_folder sensor_nan.csv wrong_header.csv; do
  case $f in
    sensor_nan.csv) word=nan ;;
    wrong_header.csv) word=header ;;
    *) word=$f ;;
  esac
  sweep "calib delay --sensor $f" 2 "$word" -- "$st" calib delay --robot "$in/good_robot.csv" \
    --sensor "$in/$f"
done

# ---- daemon configs ----
for f in missing.yaml empty.yaml a_folder corrupt.yaml daemon_unknown_key.yaml daemon_sensor.yaml \
  daemon_cpu.yaml daemon_interface.yaml daemon_replay.yaml; do
  case $f in
    daemon_unknown_key.yaml) word=exposur_us ;;
    daemon_sensor.yaml) word=readot ;;
    daemon_cpu.yaml) word=realtime.worker_cpu ;;
    daemon_interface.yaml) word=network.interface ;;
    daemon_replay.yaml) word=camera.replay.folder ;;
    *) word=$f ;;
  esac
  sweep "seamtrackd --check --config $f" 2 "$word" -- "$seamtrackd" --check --config "$in/$f"
  # Start-up must refuse the same file the same way (and exit, not serve).
  sweep "seamtrackd --config $f" 2 "$word" -- "$seamtrackd" --config "$in/$f"
done
for f in daemon_port_range.yaml daemon_port_nan.yaml daemon_backend.yaml \
  daemon_replay_missing.yaml; do
  case $f in
    daemon_port_range.yaml | daemon_port_nan.yaml) word=network.port ;;
    daemon_backend.yaml) word=camera.backend ;;
    daemon_replay_missing.yaml) word=camera.replay.folder ;;
  esac
  sweep "seamtrackd --check --config $f" 2 "$word" -- "$seamtrackd" --check --config "$in/$f"
  sweep "seamtrackd --config $f" 2 "$word" -- "$seamtrackd" --config "$in/$f"
done
sweep "seamtrackd --http nonsense" 2 "--http" -- "$seamtrackd" --check \
  --config "$in/daemon_good.yaml" --http nonsense
sweep "seamtrackd --http port 99999" 2 "--http" -- "$seamtrackd" --config "$in/daemon_good.yaml" \
  --http 127.0.0.1:99999

# ---- options: usage, conflicts, nonsense values ----
sweep "no subcommand" 2 "subcommand" -- "$st"
sweep "unknown subcommand" 2 "frobnicate" -- "$st" frobnicate
sweep "unknown option" 2 "--frob" -- "$st" sensor check --frob "$good_sensor"
sweep "sensor check without FILE" 2 "FILE" -- "$st" sensor check
sweep "schema unknown" 2 "nosuch" -- "$st" schema nosuch
sweep "seamtrackd unknown option" 2 "--frob" -- "$seamtrackd" --frob
sweep "seamtrackd no config" 2 "config" -- "$seamtrackd"
sweep "probe --rate nan" 2 "rate" -- "$st" probe 127.0.0.1:50200 --rate nan --count 1
sweep "probe --rate -1" 2 "rate" -- "$st" probe 127.0.0.1:50200 --rate -1 --count 1
sweep "probe --count 0" 2 "count" -- "$st" probe 127.0.0.1:50200 --count 0
sweep "probe port 0" 2 "port 0" -- "$st" probe 127.0.0.1:0 --count 1
sweep "probe bad host" 2 "HOST:PORT" -- "$st" probe nosuchhost:50200 --count 1
sweep "probe --drain nan" 2 "drain" -- "$st" probe 127.0.0.1:50200 --count 1 --drain nan
for v in 2 nan -1 inf; do
  sweep "demo --loss $v" 2 "--loss" -- "$st" demo --camera ideal --loss "$v" --out out
done
sweep "demo --udp --camera ideal" 2 "--camera ideal conflicts with --udp" -- "$st" demo --udp \
  --camera ideal --out out
sweep "demo --root-prior without --udp" 2 "--root-prior needs --udp" -- "$st" demo \
  --root-prior off --out out
sweep "demo --spatter without --udp" 2 "--spatter needs --udp" -- "$st" demo --spatter 0.1 \
  --out out
sweep "demo --spatter nan" 2 "--spatter" -- "$st" demo --udp --procedure track-known \
  --spatter nan --out out
sweep "demo --camera foo" 2 "--camera" -- "$st" demo --camera foo --out out
sweep "demo --procedure foo" 2 "--procedure" -- "$st" demo --procedure foo --out out
sweep "demo --skip-calibration --udp" 2 "--skip-calibration" -- "$st" demo --udp \
  --skip-calibration --out out
sweep "demo --root-prior maybe" 2 "--root-prior" -- "$st" demo --udp --root-prior maybe --out out
sweep "demo --out a file" 2 "--out" -- "$st" demo --camera ideal --out "$in/empty.yaml"
sweep "render --joint with --scenario" 2 "--joint conflicts with --scenario" -- "$st" render \
  --sensor "$good_sensor" --scenario "$in/scenario_nan.yaml" --joint butt --out out
sweep "render --y-mm with --scenario" 2 "--y-mm conflicts with --scenario" -- "$st" render \
  --sensor "$good_sensor" --scenario "$in/scenario_nan.yaml" --y-mm 1 --out out
sweep "render --bit-depth 9" 2 "--bit-depth" -- "$st" render --sensor "$good_sensor" \
  --joint butt --bit-depth 9 --out out
sweep "render --frames 0" 2 "--frames" -- "$st" render --sensor "$good_sensor" --joint butt \
  --frames 0 --out out
sweep "render --joint foo" 2 "foo" -- "$st" render --sensor "$good_sensor" --joint foo --out out
sweep "render --y-mm nan" 2 "p_S_mm" -- "$st" render --sensor "$good_sensor" --joint butt --y-mm nan \
  --out out
sweep "render without --out" 2 "--out" -- "$st" render --sensor "$good_sensor" --joint butt
sweep "process --bit-depth 0" 2 "--bit-depth" -- "$st" process --sensor "$good_sensor" \
  --bit-depth 0 --overlay ov "$images"
sweep "process --bit-depth 17" 2 "--bit-depth" -- "$st" process --sensor "$good_sensor" \
  --bit-depth 17 "$images"
sweep "process --roi 1,2" 2 "--roi" -- "$st" process --sensor "$good_sensor" --roi 1,2 "$images"
sweep "process --window nan,1" 2 "--window" -- "$st" process --sensor "$good_sensor" \
  --window nan,1 "$images"
sweep "process --max-gap nan" 2 "--max-gap" -- "$st" process --sensor "$good_sensor" \
  --max-gap nan "$images"
sweep "process --joint foo" 2 "--joint" -- "$st" process --sensor "$good_sensor" --joint foo \
  "$images"
sweep "process empty folder" 2 "no images" -- "$st" process --sensor "$good_sensor" \
  --overlay ov "$in/a_folder"
sweep "process --overlay is a file" 2 "--overlay" -- "$st" process --sensor "$good_sensor" \
  --overlay "$in/empty.yaml" "$images"
sweep "calib delay --simulate with CSVs" 2 "--robot conflicts with --simulate" -- "$st" calib \
  delay --simulate --robot "$in/robot.csv" --sensor "$in/sensor.csv"
sweep "calib delay --scenario without --simulate" 2 "--scenario needs --simulate" -- "$st" \
  calib delay --scenario "$src/robot/scenarios/delay_sine.yaml"
sweep "calib delay --write-csv without --simulate" 2 "--write-csv needs --simulate" -- "$st" \
  calib delay --robot "$in/robot.csv" --sensor "$in/sensor.csv" --write-csv csv
sweep "calib delay nothing" 2 "--simulate" -- "$st" calib delay
sweep "calib delay --max-lag-ms nan" 2 "--max-lag-ms" -- "$st" calib delay --simulate \
  --max-lag-ms nan
sweep "calib handeye missing" 2 "missing.yaml" -- "$st" calib handeye "$in/missing.yaml" -o r.yaml
sweep "calib handeye folder" 2 "a_folder" -- "$st" calib handeye "$in/a_folder" -o r.yaml

sweep "calib delay --min-lag-ms above --max-lag-ms" 2 "--min-lag-ms" -- "$st" calib delay \
  --simulate --min-lag-ms 50 --max-lag-ms 10
sweep "calib delay --write-csv a file" 2 "--write-csv" -- "$st" calib delay --simulate \
  --write-csv "$in/empty.yaml"
sweep "calib nothing" 2 "subcommand" -- "$st" calib
sweep "calib frobnicate" 2 "frobnicate" -- "$st" calib frobnicate
sweep "sensor nothing" 2 "subcommand" -- "$st" sensor
sweep "probe --count nan" 2 "--count" -- "$st" probe 127.0.0.1:50200 --count nan
sweep "probe --rate 1e9" 2 "--rate" -- "$st" probe 127.0.0.1:50200 --rate 1e9 --count 1
sweep "probe --preset -1" 2 "--preset" -- "$st" probe 127.0.0.1:50200 --preset -1 --count 1
sweep "probe --bind nonsense" 2 "--bind" -- "$st" probe 127.0.0.1:50200 --bind nonsense --count 1
sweep "render --preset foo" 2 "foo" -- "$st" render --sensor "$good_sensor" --joint butt \
  --preset foo --out out
sweep "render --sigma-px nan" 2 "sigma" -- "$st" render --sensor "$good_sensor" --joint butt \
  --sigma-px nan --out out
sweep "render --peak-fs 1e9" 2 "peak" -- "$st" render --sensor "$good_sensor" --joint butt \
  --peak-fs 1e9 --out out
sweep "render --out a file" 2 "--out" -- "$st" render --sensor "$good_sensor" --joint butt \
  --out "$in/empty.yaml"
sweep "process --method foo" 2 "--method" -- "$st" process --sensor "$good_sensor" --method foo \
  "$images"
sweep "process --stripe-csv a folder" 2 "--stripe-csv" -- "$st" process --sensor "$good_sensor" \
  --stripe-csv "$in/a_folder" "$images"
sweep "process --stripe-csv exists" 2 "--force" -- "$st" process --sensor "$good_sensor" \
  --stripe-csv "$in/robot.csv" "$images"
# A missing image among the inputs is a failed file (status error, the
# others still processed, exit 1: vision/README.md), named on stderr.
sweep "process missing image" 1 "missing.png" -- "$st" process --sensor "$good_sensor" \
  "$in/missing.png"
sweep "demo --out exists" 2 "--force" -- "$st" demo --camera ideal --out "$in/a_folder"
sweep "demo --udp --seamtrackd missing" 2 "--seamtrackd" -- "$st" demo --udp \
  --seamtrackd "$in/missing" --out out

echo "bad-input sweep: $cases cases, $((cases - failed)) as promised, $failed failed"
[ "$failed" -eq 0 ]
