#!/usr/bin/env bash
# bench/train_model.sh GENUDC NAME: retrains a shipped model (models/NAME) from scratch with the
# recorded config, seeds, step counts and thread counts, exports it and evaluates it (docs/results.md).
# Each stage runs the config's steps on the thread count the shipped model was trained with; exact
# resume makes the shipped run's pieces (refiner 800 + 1600 steps, diffusion 5000 + 7000) equal to one
# run each, so the exported weights should be the same bits (compare with cmp). Env: DATA (default
# data/), RUNS (default runs/).
#
#   chairs-32   procedural chairs (bench/benchmark_data.sh procedural), configs/chairs-32.json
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
    ;;
  *) echo "train_model.sh: unknown model '$NAME' (known: chairs-32)" >&2; exit 2 ;;
esac
RUN=$RUNS/$NAME
mkdir -p "$RUN"
for s in "${STAGES[@]}"; do
  read -r stage threads <<< "$s"
  resume=(); [ -f "$RUN/$stage.ckpt" ] && resume=(--resume)
  "$GENUDC" train "$stage" --data "$TRAIN" --config "$HERE/configs/$NAME.json" --out "$RUN" \
    --threads "$threads" "${resume[@]}" --json "$RUN/$stage.json"
done
"$GENUDC" export --run "$RUN" -o "$RUN/model" --check-data "$TRAIN"
"$GENUDC" sample --model "$RUN/model" --n 200 -o "$RUN/samples" --seed 1 --threads 2
"$GENUDC" eval --gen "$RUN/samples" --ref "$TEST" --metrics cd,emd,lfd,jsd,clean,upright --threads 2 --json "$RUN/eval.json"
echo "retrained $NAME in $RUN (model folder: $RUN/model); compare with models/$NAME"
