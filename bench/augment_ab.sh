#!/usr/bin/env bash
# bench/augment_ab.sh GENUDC OUT [MODES]: the data.augment A/B of docs/results.md at demo scale. make demo's
# pipeline (24 synthetic chairs, configs/tiny-16.json with only data.augment changed, 16^3, vae 2000 /
# diffusion 4000 / refiner 600 steps, 1 thread) once per mode, then 64 DDIM samples (seed 1) evaluated
# against the 24 training chairs (cd, clean, upright): OUT/eval_MODE.json. Reruns resume and skip what
# is done. MODES default: "none mirror up-rotations all".
set -uo pipefail
G=${1:?usage: augment_ab.sh GENUDC OUT [MODES]}
A=${2:?usage: augment_ab.sh GENUDC OUT [MODES]}
MODES=${3:-none mirror up-rotations all}
HERE=$(cd "$(dirname "$0")/.." && pwd)
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-passive}
mkdir -p "$A" && cd "$A" || exit 1
[ -d data/udc ] || { "$G" synth --category chair --n 24 -o data/meshes --seed 1 && "$G" fit data/meshes -o data/udc -r 16; } || exit 1
for mode in $MODES; do
  sed "s/\"augment\": *\"[a-z-]*\"/\"augment\": \"$mode\"/" "$HERE/configs/tiny-16.json" > "cfg_$mode.json"
  grep -q "\"augment\": \"$mode\"" "cfg_$mode.json" || { echo "augment_ab.sh: no data.augment in configs/tiny-16.json" >&2; exit 1; }
  R=run_$mode
  for s in "vae 2000" "diffusion 4000" "refiner 600"; do
    read -r st n <<< "$s"
    [ -f "$R/$st.json" ] && continue
    r=(); [ -f "$R/$st.ckpt" ] && r=(--resume)
    "$G" train "$st" --data data/udc --config "cfg_$mode.json" --out "$R" --steps "$n" --threads 1 "${r[@]}" --json "$R/$st.json" || exit 1
  done
  [ -f "eval_$mode.json" ] && continue
  rm -rf "samples_$mode"
  "$G" sample --run "$R" --n 64 -o "samples_$mode" --sampler ddim --seed 1 --threads 1 || exit 1
  "$G" eval --gen "samples_$mode" --ref data/meshes --metrics cd,clean,upright --threads 1 --json "eval_$mode.json" || exit 1
done
echo "augment_ab.sh: OUT/eval_MODE.json for $MODES"
