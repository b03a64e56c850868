#!/usr/bin/env bash
# Data-parallel training on this machine (docs/distributed.md): seconds per training step of each stage
# at the preset's batch for three layouts of 2 cores, and the bytes summed over the ranks per step.
#   1 rank x 1 thread   (shards 2: the same update as 2 ranks)
#   2 ranks x 1 thread  (mpirun -np 2, shards 2)
#   1 rank x 2 threads  (shards 1: the usual single-process update)
# Usage: bench/distributed.sh [BUILD_DIR] [CONFIG] [REPEATS]   (defaults: build tiny-32 5)
# Then the bytes per step for every preset (no steps run). Prints a markdown table.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build}
CONFIG=${2:-tiny-32}
REPEATS=${3:-5}
BIN="$BUILD/genudc"
MPI="mpirun --allow-run-as-root --oversubscribe -np 2 -x OMP_NUM_THREADS -x OMP_WAIT_POLICY"
export OMP_WAIT_POLICY=passive
field() { python3 -c "import json,sys; print(json.loads(sys.stdin.read().strip().splitlines()[-1])['$1'])"; }
measure() {  # STAGE BATCH SHARDS THREADS [mpirun prefix]
  local stage=$1 batch=$2 shards=$3 threads=$4; shift 4
  OMP_NUM_THREADS=$threads "$@" "$BIN" bench train --config "$CONFIG" --measure "$stage" --batch "$batch" \
    --shards "$shards" --repeats "$REPEATS" | field sec_per_step
}
batch_of() { python3 -c "import json; print(json.load(open('configs/$CONFIG.json'))['train']['$1'].get('batch_size', 4))"; }

echo "config $CONFIG, median of $REPEATS steps, $(nproc) cores, load $(cut -d' ' -f1 /proc/loadavg) at start"
echo
echo "| stage | batch | 1 rank x 1 thread s | 2 ranks x 1 thread s | 1 rank x 2 threads s | 2-rank speed-up | efficiency |"
echo "|---|---|---|---|---|---|---|"
for stage in vae diffusion refiner; do
  b=$(batch_of $stage)
  [ "$b" -ge 2 ] || { echo "| $stage | $b | (batch < 2: no shards) | | | | |"; continue; }
  t11=$(measure $stage "$b" 2 1)
  t21=$(measure $stage "$b" 2 1 $MPI)
  t12=$(measure $stage "$b" 1 2)
  python3 -c "a,b,c=$t11,$t21,$t12; print(f'| $stage | $b | {a:.4f} | {b:.4f} | {c:.4f} | {a/b:.2f} | {a/b/2:.0%} |')"
done
echo
echo "| preset | stage | parameters | bytes summed per step |"
echo "|---|---|---|---|"
for preset in tiny-16 tiny-32 chairs-32 paper-64 paper-128; do
  for stage in vae diffusion refiner; do
    out=$(OMP_NUM_THREADS=1 "$BIN" bench train --config "$preset" --measure $stage --batch 1 --sizes)
    echo "| $preset | $stage | $(echo "$out" | field params) | $(echo "$out" | field reduced_bytes_per_step) |"
  done
done
