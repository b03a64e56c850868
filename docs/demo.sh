#!/usr/bin/env bash
# make demo: the main job on the embedded default, end to end with the pieces that exist.
set -euo pipefail
GENUDC=${1:-build/genudc}
OUT=${2:-demo_out}
mkdir -p "$OUT"
"$GENUDC" version
