#!/usr/bin/env bash
# bench/benchmark_data.sh GENUDC SET OUT: the data of a generation benchmark (docs/results.md), fetched
# or synthesised, fitted and split, in one command (`make bench-data-procedural`, `make bench-data-real`).
#
#   procedural  `genudc synth --category chair`, 1200 shapes (seed 1): shapes 0..999 train, 1000..1199
#               held out (shapes are drawn independently per index, so an index split is a random split)
#   real        the 64 Sweet Home 3D chairs of ../shared/data/fetch_real_meshes.sh (CC0 / CC-BY, y up);
#               all of them are training data (the run config holds out 10 %, seeded)
#
# OUT/{train,test}_meshes/ (OBJ as fetched / synthesised), OUT/{train,test}_udc/ (.udc at RES^3, default
# 32), OUT/fit_{train,test}.json. Reruns reuse what exists (delete OUT to start over).
set -euo pipefail
GENUDC=${1:?usage: benchmark_data.sh GENUDC procedural|real OUT}
SET=${2:?usage: benchmark_data.sh GENUDC procedural|real OUT}
OUT=${3:?usage: benchmark_data.sh GENUDC procedural|real OUT}
RES=${RES:-32}
HERE=$(cd "$(dirname "$0")/.." && pwd)
SHARED=${GENUDC_SHARED_DIR:-$HERE/../shared}
mkdir -p "$OUT"

fit() {  # split
  if [ ! -d "$OUT/$1_udc" ]; then
    "$GENUDC" fit "$OUT/$1_meshes" -o "$OUT/$1_udc.partial" -r "$RES" --json "$OUT/fit_$1.json"
    mv "$OUT/$1_udc.partial" "$OUT/$1_udc"
  fi
}

case "$SET" in
  procedural)
    N_TRAIN=${N_TRAIN:-1000}
    N_TEST=${N_TEST:-200}
    if [ ! -d "$OUT/train_meshes" ]; then
      rm -rf "$OUT/all.partial"
      "$GENUDC" synth --category chair --n $((N_TRAIN + N_TEST)) -o "$OUT/all.partial" --seed 1
      mkdir -p "$OUT/test_meshes.partial"
      # synth names shapes chair_NNNNN.obj in index order: the last N_TEST go to the held-out split
      ls "$OUT/all.partial" | grep '\.obj$' | sort | tail -n "$N_TEST" | while read -r f; do
        mv "$OUT/all.partial/$f" "$OUT/test_meshes.partial/"
      done
      mv "$OUT/test_meshes.partial" "$OUT/test_meshes"
      mv "$OUT/all.partial" "$OUT/train_meshes"
    fi
    fit train
    fit test
    ;;
  real)
    if [ ! -d "$OUT/train_meshes" ]; then
      rm -rf "$OUT/fetch.partial"
      bash "$SHARED/data/fetch_real_meshes.sh" "$OUT/fetch.partial" chairs
      mv "$OUT/fetch.partial/chairs" "$OUT/train_meshes"
      mv "$OUT/fetch.partial/MANIFEST.tsv" "$OUT/MANIFEST.tsv"
      rm -rf "$OUT/fetch.partial"
    fi
    fit train
    ;;
  *) echo "benchmark_data.sh: unknown set '$SET' (known: procedural, real)" >&2; exit 2 ;;
esac
echo "benchmark data '$SET' in $OUT: $(ls "$OUT/train_udc" | wc -l) training grids$( [ -d "$OUT/test_udc" ] && echo ", $(ls "$OUT/test_udc" | wc -l) held out")"
