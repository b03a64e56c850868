#!/usr/bin/env bash
# Data-parallel training on this machine (docs/distributed.md): seconds per training step of each stage
# at the preset's batch for these layouts of 2 cores, and the bytes summed over the ranks per step.
#   1 rank x 1 thread        (shards 2: the same update as 2 ranks)
#   2 ranks x 1 thread, on   (mpirun -np 2, shards 2, gradient buckets summed during the backward pass)
#   2 ranks x 1 thread, off  (the same with --no-overlap: one sum after the backward pass)
#   1 rank x 2 threads       (shards 1: the usual single-process update)
# Each layout is one fresh process (or mpirun) of `genudc bench train --measure`: median of REPEATS steps
# after a warm-up step. The layouts are measured in turn, ROUNDS times (on a shared machine the load
# changes: alternating keeps them side by side); a cell is the median over the rounds.
# Usage: bench/distributed.sh [BUILD_DIR] [CONFIGS] [REPEATS] [ROUNDS] [BUCKET_MB]
#        (defaults: build tiny-16,tiny-32 3 3 1)
# Then the bytes per step and the buckets for every preset (no steps run). Prints markdown tables.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build}
CONFIGS=${2:-tiny-16,tiny-32}
REPEATS=${3:-3}
ROUNDS=${4:-3}
BUCKET_MB=${5:-1}
BIN="$BUILD/genudc"
MPI="mpirun --allow-run-as-root --oversubscribe -np 2 -x OMP_NUM_THREADS -x OMP_WAIT_POLICY"
export OMP_WAIT_POLICY=passive
field() { python3 -c "import json,sys; print(json.loads(sys.stdin.read().strip().splitlines()[-1])['$1'])"; }
measure() {  # CONFIG STAGE BATCH SHARDS THREADS "EXTRA ARGS" [mpirun prefix]
  local config=$1 stage=$2 batch=$3 shards=$4 threads=$5 extra=$6; shift 6
  # shellcheck disable=SC2086
  OMP_NUM_THREADS=$threads "$@" "$BIN" bench train --config "$config" --measure "$stage" --batch "$batch" \
    --shards "$shards" --repeats "$REPEATS" --bucket-mb "$BUCKET_MB" $extra | field sec_per_step
}
batch_of() { python3 -c "import json; print(json.load(open('configs/$1.json'))['train']['$2'].get('batch_size', 4))"; }
median() { python3 -c "import statistics,sys; print(statistics.median(float(x) for x in sys.argv[1:]))" "$@"; }

echo "configs $CONFIGS, median of $REPEATS steps, median of $ROUNDS alternating rounds, buckets of $BUCKET_MB MiB,"
echo "$(nproc) cores, $(uptime | sed 's/.*load/load/') at start"
echo
echo "| config | stage | batch | 1r x 1t s | 2r x 1t on s | 2r x 1t off s | 1r x 2t s | on / off | 2r on speed-up vs 1r x 1t | 2r on / 1r x 2t |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for config in ${CONFIGS//,/ }; do
  for stage in vae diffusion refiner; do
    b=$(batch_of "$config" $stage)
    [ "$b" -ge 2 ] || { echo "| $config | $stage | $b | (batch < 2: no shards) | | | | | | |"; continue; }
    t11=() ton=() toff=() t12=()
    for _ in $(seq "$ROUNDS"); do
      t11+=("$(measure "$config" $stage "$b" 2 1 "")")
      ton+=("$(measure "$config" $stage "$b" 2 1 "" $MPI)")
      toff+=("$(measure "$config" $stage "$b" 2 1 --no-overlap $MPI)")
      t12+=("$(measure "$config" $stage "$b" 1 2 "")")
    done
    a=$(median "${t11[@]}") on=$(median "${ton[@]}") off=$(median "${toff[@]}") c=$(median "${t12[@]}")
    python3 -c "a,n,f,c=$a,$on,$off,$c; print(f'| $config | $stage | $b | {a:.4f} | {n:.4f} | {f:.4f} | {c:.4f} | {n/f:.3f} | {a/n:.2f} | {n/c:.2f} |')"
  done
done
echo
echo "load $(cut -d' ' -f1-3 /proc/loadavg) at the end"
echo
echo "| preset | stage | parameters | bytes summed per step | buckets of $BUCKET_MB MiB |"
echo "|---|---|---|---|---|"
for preset in tiny-16 tiny-32 chairs-32 paper-64 paper-128; do
  for stage in vae diffusion refiner; do
    out=$(OMP_NUM_THREADS=1 "$BIN" bench train --config "$preset" --measure $stage --batch 1 --sizes --bucket-mb "$BUCKET_MB")
    echo "| $preset | $stage | $(echo "$out" | field params) | $(echo "$out" | field reduced_bytes_per_step) | $(echo "$out" | field buckets) |"
  done
done
