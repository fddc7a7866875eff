#!/bin/bash
# Regenerates the committed synthetic image sets testdata/images/<joint>_<set>/
# and <family>_<set>/ (NNN.png + NNN.json) byte for byte:
#   testdata/generate.sh [path/to/seamtrack]     (default build/default/cli/seamtrack)
# Every image is one `seamtrack render` call with fixed parameters (the table
# below, from fixed low-discrepancy sequences) and a fixed seed; nothing
# depends on the clock or the machine. testdata/README.md describes the sets;
# testdata/images/index.tsv lists every image's parameters.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(cd "$here/.." && pwd)"
seamtrack="${1:-$repo/build/default/cli/seamtrack}"
if [ ! -x "$seamtrack" ]; then
  echo "generate.sh: no seamtrack binary at $seamtrack (build it: cmake --build --preset default --target seamtrack)" >&2
  exit 2
fi
sensor="$repo/testdata/sensor.yaml"
out="$repo/testdata/images"
per_set=8
rm -rf "$out"
mkdir -p "$out"
printf "set\timage\tjoint\ty_mm\tz_mm\talpha_deg\tsigma_px\tpeak_fs\tjoint_params\tseed\tdropout_at_seam\n" > "$out/index.tsv"

# frac(i * a + b): a fixed, well-spread sequence in [0, 1).
seq_value() { awk -v i="$1" -v a="$2" -v b="$3" -v lo="$4" -v hi="$5" -v fmt="$6" \
  'BEGIN { x = i * a + b; x = x - int(x); printf fmt, lo + (hi - lo) * x }'; }

joints=(butt lap fillet v_groove)
sets=(clean noisy hard)
for ji in 0 1 2 3; do
  joint=${joints[$ji]}
  # Seam depth range per joint: the whole profile must fit the 10 mm depth
  # range (z_S -4.85 .. 5.24 mm at the centre column).
  case $joint in
    butt) zlo=-3.0; zhi=3.5 ;;
    lap) zlo=-1.5; zhi=3.5 ;;
    fillet) zlo=-1.0; zhi=3.5 ;;
    v_groove) zlo=-0.5; zhi=3.8 ;;
  esac
  for si in 0 1 2; do
    set=${sets[$si]}
    dir="$out/${joint}_${set}"
    for ((i = 0; i < per_set; i++)); do
      k=$((i + 3 * si))  # the sets differ in geometry too
      y=$(seq_value $k 0.6180339887 0.11 -4.5 4.5 "%.3f")
      z=$(seq_value $k 0.4142135624 0.37 $zlo $zhi "%.3f")
      alpha=$(seq_value $k 0.7320508076 0.53 -15 15 "%.2f")
      sigma=$(seq_value $k 0.2360679775 0.19 1.0 2.0 "%.2f")
      peak=$(seq_value $k 0.8284271247 0.61 0.60 0.95 "%.3f")
      case $joint in
        butt)
          gap=$(seq_value $k 0.3027756377 0.05 0.0 0.4 "%.3f")
          mis=$(seq_value $k 0.1622776602 0.43 -0.3 0.3 "%.3f")
          params=(--gap-mm "$gap" --mismatch-mm "$mis"); desc="gap_mm=$gap mismatch_mm=$mis" ;;
        lap)
          step=$(seq_value $k 0.3027756377 0.21 1.0 2.5 "%.3f")
          params=(--step-mm "$step"); desc="step_mm=$step" ;;
        fillet)
          open=$(seq_value $k 0.3027756377 0.29 75 110 "%.1f")
          params=(--opening-deg "$open"); desc="opening_angle_deg=$open" ;;
        v_groove)
          open=$(seq_value $k 0.3027756377 0.33 50 90 "%.1f")
          gap=$(seq_value $k 0.1622776602 0.71 0.0 0.6 "%.3f")
          depth=$(seq_value $k 0.6457513111 0.17 1.5 2.5 "%.3f")
          thick=$(awk -v d="$depth" 'BEGIN { printf "%.3f", d + 1.0 }')
          params=(--opening-deg "$open" --gap-mm "$gap" --depth-mm "$depth" --thickness-mm "$thick")
          desc="opening_angle_deg=$open gap_mm=$gap depth_mm=$depth plate_thickness_mm=$thick" ;;
      esac
      seed=$((1000 * ji + 100 * si + i))
      extra=()
      at_seam=0
      # Two hard images per joint hide the stripe at the seam: a careful
      # pipeline must flag them (their JSON says expect.flag = true).
      if [ "$set" = hard ] && { [ $i -eq 2 ] || [ $i -eq 6 ]; }; then extra=(--dropout-at-seam); at_seam=1; fi
      name=$(printf "%03d" $i)
      "$seamtrack" render --quiet --sensor "$sensor" --out "$dir" --name "$name" --joint "$joint" \
        --y-mm "$y" --z-mm "$z" --alpha-deg "$alpha" --sigma-px "$sigma" --peak-fs "$peak" \
        "${params[@]}" --preset "$set" --seed "$seed" "${extra[@]}"
      printf "%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n" "${joint}_${set}" "$name" "$joint" "$y" "$z" \
        "$alpha" "$sigma" "$peak" "$desc" "$seed" "$at_seam" >> "$out/index.tsv"
    done
  done
done
# Sets drawn from the random-scene ranges of the accuracy suites (sim/README.md,
# "Random test scenes"): alpha -25 .. 25 deg for every joint, walls diffuse
# (even images) or shiny (odd images, --shiny-walls).
#   butt-tilt_<set>  butt joints, gap 0 .. 1 mm, mismatch -0.5 .. 0.5 mm
#   pure-step_<set>  butt joints with gap 0, |mismatch| 0.05 .. 0.5 mm, either sign
#   tilted_<set>     one lap, one fillet and one v_groove joint each
per_new=4
families=(butt-tilt pure-step tilted)
for fi in 0 1 2; do
  family=${families[$fi]}
  for si in 0 1 2; do
    set=${sets[$si]}
    dir="$out/${family}_${set}"
    count=$per_new
    [ $family = tilted ] && count=3
    for ((i = 0; i < count; i++)); do
      k=$((i + 5 * si))
      y=$(seq_value $k 0.6180339887 0.29 -4.5 4.5 "%.3f")
      alpha=$(seq_value $k 0.7320508076 0.07 -25 25 "%.2f")
      sigma=$(seq_value $k 0.2360679775 0.43 1.0 2.0 "%.2f")
      peak=$(seq_value $k 0.8284271247 0.17 0.60 0.95 "%.3f")
      walls=()
      wdesc=diffuse
      if [ $((i % 2)) -eq 1 ]; then walls=(--shiny-walls); wdesc=shiny; fi
      joint=butt
      case $family in
        butt-tilt)
          z=$(seq_value $k 0.4142135624 0.61 -2.0 2.0 "%.3f")
          gap=$(seq_value $k 0.3027756377 0.13 0.0 1.0 "%.3f")
          mis=$(seq_value $k 0.1622776602 0.57 -0.5 0.5 "%.3f")
          params=(--gap-mm "$gap" --mismatch-mm "$mis"); desc="gap_mm=$gap mismatch_mm=$mis" ;;
        pure-step)
          z=$(seq_value $k 0.4142135624 0.61 -2.0 2.0 "%.3f")
          mag=$(seq_value $k 0.3027756377 0.13 0.05 0.5 "%.3f")
          mis=$(awk -v m="$mag" -v i="$k" 'BEGIN { printf "%.3f", (i % 2 ? -m : m) }')
          params=(--gap-mm 0 --mismatch-mm "$mis"); desc="gap_mm=0 mismatch_mm=$mis" ;;
        tilted)
          case $i in
            0) joint=lap
               z=$(seq_value $k 0.4142135624 0.61 -1.0 2.5 "%.3f")
               step=$(seq_value $k 0.3027756377 0.13 1.0 2.5 "%.3f")
               params=(--step-mm "$step"); desc="step_mm=$step" ;;
            1) joint=fillet
               z=$(seq_value $k 0.4142135624 0.61 -0.5 2.5 "%.3f")
               open=$(seq_value $k 0.3027756377 0.13 75 110 "%.1f")
               params=(--opening-deg "$open"); desc="opening_angle_deg=$open" ;;
            *) joint=v_groove
               z=$(seq_value $k 0.4142135624 0.61 -0.5 3.0 "%.3f")
               open=$(seq_value $k 0.3027756377 0.13 50 90 "%.1f")
               gap=$(seq_value $k 0.1622776602 0.57 0.0 0.6 "%.3f")
               depth=$(seq_value $k 0.6457513111 0.31 1.5 2.5 "%.3f")
               thick=$(awk -v d="$depth" 'BEGIN { printf "%.3f", d + 1.0 }')
               params=(--opening-deg "$open" --gap-mm "$gap" --depth-mm "$depth" --thickness-mm "$thick")
               desc="opening_angle_deg=$open gap_mm=$gap depth_mm=$depth plate_thickness_mm=$thick" ;;
          esac ;;
      esac
      seed=$((5000 + 1000 * fi + 100 * si + i))
      extra=()
      at_seam=0
      if [ "$set" = hard ] && [ $i -eq 2 ]; then extra=(--dropout-at-seam); at_seam=1; fi
      name=$(printf "%03d" $i)
      "$seamtrack" render --quiet --sensor "$sensor" --out "$dir" --name "$name" --joint "$joint" \
        --y-mm "$y" --z-mm "$z" --alpha-deg "$alpha" --sigma-px "$sigma" --peak-fs "$peak" \
        "${params[@]}" "${walls[@]}" --preset "$set" --seed "$seed" "${extra[@]}"
      printf "%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n" "${family}_${set}" "$name" "$joint" "$y" "$z" \
        "$alpha" "$sigma" "$peak" "$desc walls=$wdesc" "$seed" "$at_seam" >> "$out/index.tsv"
    done
  done
done
echo "generate.sh: wrote $(find "$out" -name '*.png' | wc -l) images to $out ($(du -sh "$out" | cut -f1))"
