#!/usr/bin/env bash
# make demo: the whole GenUDC pipeline on this machine, from nothing (only the repo and ../shared):
#   0. sample and render 16 shapes from the shipped pretrained model (models/chairs-32, seconds);
#   synthesise a category -> fit UDC grids -> train VAE, latent diffusion, vertex refiner (tiny-16)
#   -> sample -> extract -> render; plus fit / round-trip / render one bundled real mesh.
# Output: $OUT/ with meshes, PNG grids, loss curves (CSV + PNG) and summary.json.
# The step counts are cut to fit the 15-minute budget on 2 cores (override with DEMO_*_STEPS).
set -euo pipefail
GENUDC=${1:-build/genudc}
OUT=${2:-demo_out}
HERE=$(cd "$(dirname "$0")/.." && pwd)
CONFIG=${DEMO_CONFIG:-$HERE/configs/tiny-16.json}
CATEGORY=${DEMO_CATEGORY:-chair}
N_SHAPES=${DEMO_SHAPES:-24}
RES=$(sed -n 's/.*"resolution": *\([0-9]*\).*/\1/p' "$CONFIG" | head -1)
VAE_STEPS=${DEMO_VAE_STEPS:-2000}
DIFF_STEPS=${DEMO_DIFFUSION_STEPS:-4000}
REF_STEPS=${DEMO_REFINER_STEPS:-600}
N_SAMPLES=${DEMO_SAMPLES:-8}
REAL=${DEMO_REAL_MESH:-${GENUDC_SHARED_DIR:-$HERE/../shared}/data/meshes/cc0_79_chair.obj}

rm -rf "$OUT"
mkdir -p "$OUT"/{data,run,samples,real}
"$GENUDC" version | tee "$OUT/version.txt"
now() { date +%s.%N; }
elapsed() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }'; }
T0=$(now)

MODEL=${DEMO_MODEL:-$HERE/models/chairs-32}
T_PRETRAINED=0
if [ -f "$MODEL/config.json" ]; then
  echo "== 0. sample 16 shapes from the shipped model $(basename "$MODEL") (no training)"
  t=$(now)
  "$GENUDC" sample --model "$MODEL" --n 16 -o "$OUT/pretrained" --seed 1 --trajectory
  "$GENUDC" render "$OUT"/pretrained/sample_*.obj -o "$OUT/pretrained_samples.png" --grid 8x2 --size 160
  cp "$OUT/pretrained/sample_0000_trajectory.png" "$OUT/pretrained_trajectory.png"
  T_PRETRAINED=$(elapsed "$t")
fi

echo "== 1. synthesise $N_SHAPES ${CATEGORY}s"
t=$(now); "$GENUDC" synth --category "$CATEGORY" --n "$N_SHAPES" -o "$OUT/data/meshes" --seed 1; T_SYNTH=$(elapsed "$t")

echo "== 2. fit them at ${RES}^3"
t=$(now); "$GENUDC" fit "$OUT/data/meshes" -o "$OUT/data/udc" -r "$RES" --json "$OUT/data/fit.json"; T_FIT=$(elapsed "$t")

echo "== 3. train the three stages ($CONFIG)"
train() {  # stage steps
  "$GENUDC" train "$1" --data "$OUT/data/udc" --config "$CONFIG" --out "$OUT/run" --steps "$2" --json "$OUT/run/$1.json"
}
t=$(now); train vae "$VAE_STEPS"; T_VAE=$(elapsed "$t")
t=$(now); train diffusion "$DIFF_STEPS"; T_DIFF=$(elapsed "$t")
t=$(now); train refiner "$REF_STEPS"; T_REF=$(elapsed "$t")
for s in vae diffusion refiner; do cp "$OUT/run/${s}_loss.csv" "$OUT/run/${s}_loss.png" "$OUT/"; done

echo "== 4. sample $N_SAMPLES shapes (DDIM) and extract them"
t=$(now); "$GENUDC" sample --run "$OUT/run" --n "$N_SAMPLES" -o "$OUT/samples" --sampler ddim --seed 1; T_SAMPLE=$(elapsed "$t")

echo "== 5. render samples beside training shapes"
mapfile -t TRAIN_MESHES < <(ls "$OUT"/data/meshes/*.obj | head -n "$N_SAMPLES")
mapfile -t SAMPLE_MESHES < <(ls "$OUT"/samples/*.obj 2>/dev/null || true)
"$GENUDC" render "${TRAIN_MESHES[@]}" -o "$OUT/training_shapes.png" --grid "$((N_SAMPLES / 2))x2" --size 192
if [ "${#SAMPLE_MESHES[@]}" -gt 0 ]; then
  "$GENUDC" render "${SAMPLE_MESHES[@]}" -o "$OUT/samples.png" --grid "$((N_SAMPLES / 2))x2" --size 192
  # one image: training shapes on the top row, samples on the bottom row
  half=$((N_SAMPLES / 2))
  "$GENUDC" render "${TRAIN_MESHES[@]:0:$half}" "${SAMPLE_MESHES[@]:0:$half}" -o "$OUT/training_vs_samples.png" \
    --grid "${half}x2" --size 192
else
  echo "warning: every sample extracted to an empty mesh (see summary.json)"
fi

echo "== 6. real mesh: fit, round-trip, render ($(basename "$REAL"))"
t=$(now)
"$GENUDC" fit "$REAL" -o "$OUT/real" -r 64
REAL_UDC=$(ls "$OUT"/real/*.udc | head -1)
"$GENUDC" extract "$REAL_UDC" -o "$OUT/real/extracted.obj" --orient
"$GENUDC" roundtrip "$REAL" -r 64 --json "$OUT/real/roundtrip.json"
"$GENUDC" render "$REAL" "$OUT/real/extracted.obj" -o "$OUT/real.png" --grid 2x1 --size 256
T_REAL=$(elapsed "$t")

jsonfile() { if [ -s "$1" ]; then cat "$1"; else echo null; fi; }
cat > "$OUT/summary.json" <<EOF
{
  "config": "$CONFIG",
  "category": "$CATEGORY",
  "shapes": $N_SHAPES,
  "resolution": $RES,
  "seconds": {"pretrained_sample": $T_PRETRAINED, "synth": $T_SYNTH, "fit": $T_FIT, "train_vae": $T_VAE, "train_diffusion": $T_DIFF,
              "train_refiner": $T_REF, "sample": $T_SAMPLE, "real_mesh": $T_REAL, "total": $(elapsed "$T0")},
  "stages": {"vae": $(jsonfile "$OUT/run/vae.json"), "diffusion": $(jsonfile "$OUT/run/diffusion.json"),
             "refiner": $(jsonfile "$OUT/run/refiner.json")},
  "real_mesh_roundtrip": $(jsonfile "$OUT/real/roundtrip.json"),
  "paths": {"pretrained_samples_png": "pretrained_samples.png", "pretrained_trajectory_png": "pretrained_trajectory.png",
            "training_shapes_png": "training_shapes.png", "samples_png": "samples.png",
            "training_vs_samples_png": "training_vs_samples.png", "real_png": "real.png",
            "loss_csv": ["vae_loss.csv", "diffusion_loss.csv", "refiner_loss.csv"],
            "loss_png": ["vae_loss.png", "diffusion_loss.png", "refiner_loss.png"],
            "samples": "samples/", "run": "run/", "training_meshes": "data/meshes/", "training_udc": "data/udc/"}
}
EOF
echo "== done in $(elapsed "$T0") s: $OUT/summary.json"
