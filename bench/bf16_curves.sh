#!/usr/bin/env bash
# bench/bf16_curves.sh GENUDC DATA OUT [STEPS] [THREADS] [CONFIG]: short training runs in fp32 and in
# bf16 (`genudc train --precision`), two seeds each, for the VAE, the latent diffusion (on the fp32
# seed-1 VAE, so the four diffusion runs share their latents) and the vertex refiner, and one plot per
# stage with the four curves (OUT/bf16_vae.png, OUT/bf16_diffusion.png, OUT/bf16_refiner.png; `genudc
# bench plot`). STAGES="vae refiner" (environment) runs a subset; diffusion needs vae. Prints the mean loss of
# the last 10 % of the steps of each run. DATA: a folder of .udc files at CONFIG's resolution
# (default configs/tiny-32.json). docs/training.md, "bf16 mixed precision".
set -euo pipefail
GENUDC=${1:?usage: bf16_curves.sh GENUDC DATA OUT [STEPS] [THREADS] [CONFIG]}
DATA=${2:?usage: bf16_curves.sh GENUDC DATA OUT [STEPS] [THREADS] [CONFIG]}
OUT=${3:?usage: bf16_curves.sh GENUDC DATA OUT [STEPS] [THREADS] [CONFIG]}
STEPS=${4:-300}
THREADS=${5:-2}
HERE=$(cd "$(dirname "$0")/.." && pwd)
CONFIG=${6:-$HERE/configs/tiny-32.json}
mkdir -p "$OUT"

# OUT/config-sSEED.json: CONFIG with every stage's seed SEED and STEPS steps, checkpoints at the end.
make_config() {
  /usr/bin/python3 - "$CONFIG" "$1" "$STEPS" "$OUT/config-s$1.json" <<'PY'
import json, sys
cfg = json.load(open(sys.argv[1]))
for st in ("vae", "diffusion", "refiner"):
    s = cfg.setdefault("train", {}).setdefault(st, {})
    s["seed"], s["steps"], s["checkpoint_every"] = int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[3])
json.dump(cfg, open(sys.argv[4], "w"), indent=2)
PY
}

# tail mean: the mean loss of the last 10 % of the steps of a loss CSV
tail_mean() {
  /usr/bin/python3 - "$1" <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
tail = rows[-max(1, len(rows) // 10):]
print(f"{sum(float(r['loss']) for r in tail) / len(tail):.6g}")
PY
}

train() {  # STAGE PREC SEED RUN
  "$GENUDC" train "$1" --data "$DATA" --config "$OUT/config-s$3.json" --out "$4" --precision "$2" \
    --threads "$THREADS" --json "$4/$1.json" > "$4.log" 2>&1
  tail -1 "$4.log"
}

for seed in 1 2; do make_config $seed; done
for stage in ${STAGES:-vae diffusion refiner}; do
  curves=()
  for seed in 1 2; do
    for prec in fp32 bf16; do
      run=$OUT/$stage-$prec-s$seed
      if [ "$stage" = diffusion ]; then  # the fp32 seed-1 VAE for every diffusion run
        mkdir -p "$run"
        cp "$OUT/vae-fp32-s1/vae.ckpt" "$run/vae.ckpt"
      fi
      [ -f "$run/${stage}_loss.csv" ] || train $stage $prec $seed "$run"
      echo "$stage $prec seed $seed: last-10% mean loss $(tail_mean "$run/${stage}_loss.csv")"
      curves+=("$prec seed $seed=$run/${stage}_loss.csv")
    done
  done
  "$GENUDC" bench plot --stage $stage -o "$OUT/bf16_$stage.png" \
    --title "$(basename "$CONFIG" .json) $stage: fp32 vs bf16, 2 seeds" "${curves[@]}"
done
