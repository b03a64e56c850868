#!/usr/bin/env bash
# bench/train_model.sh GENUDC NAME: retrains a shipped model (models/NAME) from scratch with the
# recorded config, seeds, step counts and thread counts, exports it and evaluates it (docs/results.md).
# Each stage runs the config's steps on the thread count the shipped model was trained with; exact
# resume makes the shipped run's pieces (refiner 800 + 1600 steps, diffusion 5000 + 7000) equal to one
# run each, so the exported weights should be the same bits: the script ends with `genudc info
# --compare` of each exported file against models/NAME. Env: DATA (default
# data/), RUNS (default runs/).
#
#   chairs-32        procedural chairs (bench/benchmark_data.sh procedural), configs/chairs-32.json
#   real-chairs-32   the 64 Sweet Home 3D chairs (bench/benchmark_data.sh real), configs/real-chairs-32.json;
#                    64 samples evaluated against the run's training split and its held-out split
#   chairs-32-joint  the ablation (joint F+V latent diffusion, no refiner) on the procedural chairs; not
#                    shipped, evaluated like chairs-32
set -euo pipefail
GENUDC=${1:?usage: train_model.sh GENUDC NAME}
NAME=${2:?usage: train_model.sh GENUDC NAME}
HERE=$(cd "$(dirname "$0")/.." && pwd)
DATA=${DATA:-$HERE/data}
RUNS=${RUNS:-$HERE/runs}
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-passive}
case "$NAME" in
  chairs-32)
    bash "$HERE/bench/benchmark_data.sh" "$GENUDC" procedural "$DATA/procedural"
    TRAIN=$DATA/procedural/train_udc
    TEST=$DATA/procedural/test_meshes
    # stage threads (as the shipped model was trained)
    STAGES=("vae 1" "refiner 1" "diffusion 2")
    N_SAMPLES=200
    ;;
  real-chairs-32)
    bash "$HERE/bench/benchmark_data.sh" "$GENUDC" real "$DATA/real"
    TRAIN=$DATA/real/train_udc
    TEST=""  # the run's own held-out split (RUN/split.json), below
    STAGES=("vae 1 1000" "vae 2" "refiner 1" "diffusion 2")
    N_SAMPLES=64
    ;;
  chairs-32-joint)
    bash "$HERE/bench/benchmark_data.sh" "$GENUDC" procedural "$DATA/procedural"
    TRAIN=$DATA/procedural/train_udc
    TEST=$DATA/procedural/test_meshes
    STAGES=("vae 1" "diffusion 1")
    N_SAMPLES=200
    ;;
  *) echo "train_model.sh: unknown model '$NAME' (known: chairs-32, real-chairs-32, chairs-32-joint)" >&2; exit 2 ;;
esac
RUN=$RUNS/$NAME
mkdir -p "$RUN"
# STAGES entries: "stage threads [steps]"; a stage listed twice continues (exact resume) to the later
# step count on its own thread count, as the shipped run did.
for s in "${STAGES[@]}"; do
  read -r stage threads steps <<< "$s"
  resume=(); [ -f "$RUN/$stage.ckpt" ] && resume=(--resume)
  upto=(); [ -n "$steps" ] && upto=(--steps "$steps")
  "$GENUDC" train "$stage" --data "$TRAIN" --config "$HERE/configs/$NAME.json" --out "$RUN" \
    --threads "$threads" "${resume[@]}" "${upto[@]}" --json "$RUN/$stage.json"
done
"$GENUDC" export --run "$RUN" -o "$RUN/model" --check-data "$TRAIN"
"$GENUDC" sample --model "$RUN/model" --n "$N_SAMPLES" -o "$RUN/samples" --seed 1 --threads 2
METRICS=cd,emd,lfd,jsd,clean,upright
if [ -n "$TEST" ]; then
  "$GENUDC" eval --gen "$RUN/samples" --ref "$TEST" --metrics $METRICS --threads 2 --json "$RUN/eval.json"
else
  # the run's split by name: links to the .udc grids of each side
  for side in train holdout; do
    rm -rf "$RUN/ref_$side"; mkdir -p "$RUN/ref_$side"
    # split.json lists one name per line under "train": [...] and "holdout": [...]
    awk -v side="\"$side\":" '$1 == side {on = 1; next} /\]/ {on = 0} on {gsub(/[",[:space:]]/, ""); print}' "$RUN/split.json" |
      while read -r stem; do ln -s "$TRAIN/$stem.udc" "$RUN/ref_$side/$stem.udc"; done
    "$GENUDC" eval --gen "$RUN/samples" --ref "$RUN/ref_$side" --metrics $METRICS --threads 2 --json "$RUN/eval_$side.json"
  done
fi
# The shipped weights, tensor by tensor (metadata such as the run folder's config text may differ).
if [ -d "$HERE/models/$NAME" ]; then
  same=yes
  for f in "$HERE/models/$NAME"/*.safetensors; do
    "$GENUDC" info "$RUN/model/$(basename "$f")" --compare "$f" || same=no
  done
  echo "retrained $NAME in $RUN (model folder: $RUN/model); tensors identical to models/$NAME: $same"
else
  echo "retrained $NAME in $RUN (model folder: $RUN/model)"
fi
