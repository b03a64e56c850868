#!/usr/bin/env bash
# Layering: a folder includes only itself and the folders before it in
#   tensor -> nn -> udc -> train -> eval -> cli, bench   (cli and bench are one layer: the genudc binary)
# Checks every #include "folder/..." in their .cpp/.h files; tests/ may include anything.
set -euo pipefail
cd "$(dirname "$0")/.."
layers=(tensor nn udc train eval cli bench)
rank() { case $1 in tensor) echo 0 ;; nn) echo 1 ;; udc) echo 2 ;; train) echo 3 ;; eval) echo 4 ;;
                    cli | bench) echo 5 ;; *) echo -1 ;; esac; }
fail=0
for d in "${layers[@]}"; do
  r=$(rank "$d")
  while IFS= read -r hit; do
    top=$(sed -E 's/^[^:]*:[0-9]+:[[:space:]]*#include "([A-Za-z_]+)\/.*/\1/' <<<"$hit")
    [ "$top" != "$hit" ] || continue  # a sibling include ("x.h", "../x.h")
    if [ "$(rank "$top")" -gt "$r" ]; then
      echo "layers: $hit  ($d must not include $top/)" >&2
      fail=1
    fi
  done < <(grep -rnE '^[[:space:]]*#include "' "$d" --include='*.cpp' --include='*.h' || true)
done
[ "$fail" -eq 0 ] && echo "layers: no folder includes a later one (${layers[*]})"
exit "$fail"
