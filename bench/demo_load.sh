#!/usr/bin/env bash
# bench/demo_load.sh GENUDC [OUT]: issue 16's demo check. Runs docs/demo.sh alone, then beside exactly one
# single-threaded busy loop (started before, killed after), and prints each part's seconds side by side
# with the ratio (target: the whole demo within 2x of its time alone). Run it on an otherwise idle machine.
set -euo pipefail
G=${1:?usage: demo_load.sh GENUDC [OUT]}
OUT=${2:-$(mktemp -d)}
HERE=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$OUT"
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-2}  # as make demo

bash "$HERE/docs/demo.sh" "$G" "$OUT/alone" > "$OUT/alone.log" 2>&1
bash -c 'while :; do :; done' &
LOOP=$!
trap 'kill "$LOOP" 2> /dev/null || true' EXIT
bash "$HERE/docs/demo.sh" "$G" "$OUT/loaded" > "$OUT/loaded.log" 2>&1
kill "$LOOP"

python3 - "$OUT/alone/summary.json" "$OUT/loaded/summary.json" <<'PY'
import json, sys
alone, loaded = (json.load(open(p))["seconds"] for p in sys.argv[1:3])
print(f"{'part':<20}{'alone s':>10}{'1 loop s':>10}{'ratio':>8}")
for part, t in alone.items():
    ratio = f"{loaded[part] / t:.2f}" if t >= 1 else "-"
    print(f"{part:<20}{t:>10.1f}{loaded[part]:>10.1f}{ratio:>8}")
print(f"target: total ratio <= 2 ({'met' if loaded['total'] <= 2 * alone['total'] else 'missed'})")
PY
