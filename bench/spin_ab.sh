#!/usr/bin/env bash
# bench/spin_ab.sh GENUDC [ROUNDS]: the OpenMP spin-count A/B of docs/training.md. For each spin count
# (genudc's default 1000, 10000, 30000, libgomp's 300000) one `genudc bench train --config tiny-16
# --load 1` (quiet and beside one busy loop, in one run), the counts alternated ROUNDS times (default 4);
# prints the median of the rounds per stage and batch.
set -euo pipefail
G=${1:?usage: spin_ab.sh GENUDC [ROUNDS]}
ROUNDS=${2:-4}
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT
COUNTS=${COUNTS:-default 10000 30000 300000}  # the order within a round: reverse it to check for order effects
for round in $(seq "$ROUNDS"); do
  for sc in $COUNTS; do
    if [ "$sc" = default ]; then spin=(env -u GOMP_SPINCOUNT); else spin=(env GOMP_SPINCOUNT="$sc"); fi
    "${spin[@]}" "$G" bench train --config tiny-16 --torch off --repeats 7 --threads 2 --load 1 \
      --json "$OUT/${sc}_$round.json" > /dev/null
  done
done
python3 - "$OUT" "$ROUNDS" $COUNTS <<'PY'
import json, statistics as st, sys
out, rounds, counts = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
med = {}
for sc in counts:
    per = {}
    for r in range(1, rounds + 1):
        for row in json.load(open(f"{out}/{sc}_{r}.json"))["rows"]:
            q, l = per.setdefault((row["stage"], row["batch"]), ([], []))
            q.append(row["genudc"]["sec_per_step"]); l.append(row["genudc_loaded"]["sec_per_step"])
    med[sc] = {k: (st.median(q), st.median(l)) for k, (q, l) in per.items()}
print("| stage, batch | quiet s: " + " / ".join(counts) + " | beside 1 loop: " + " / ".join(counts) + " |")
print("|---|---|---|")
for k in med[counts[0]]:
    q = " / ".join(f"{med[s][k][0]:.4f}" for s in counts)
    l = " / ".join(f"{100 * med[s][k][0] / med[s][k][1]:.0f}" for s in counts)
    print(f"| {k[0]} {k[1]} | {q} | {l} % |")
PY
