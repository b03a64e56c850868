#!/usr/bin/env bash
# Line budget: no C++ file (.cpp/.h) in the source folders is longer than BUDGET lines, except the
# files listed in .ci/line_budget_allow.txt ("path reason", one a line; '#' starts a comment).
# An allow-list entry whose file is gone or back within the budget is an error too, so the list
# stays short. Usage: .ci/line_budget.sh [BUDGET]   (default 600)
set -euo pipefail
cd "$(dirname "$0")/.."
budget=${1:-600}
allow_file=.ci/line_budget_allow.txt

declare -A allowed=()
if [ -f "$allow_file" ]; then
  while read -r path reason; do
    [[ -z "$path" || "$path" == \#* ]] && continue
    if [ -z "$reason" ]; then echo "line_budget: $allow_file: '$path' has no reason" >&2; exit 1; fi
    allowed[$path]=$reason
  done < "$allow_file"
fi

fail=0
while IFS= read -r f; do
  n=$(wc -l < "$f")
  if [ "$n" -gt "$budget" ] && [ -z "${allowed[$f]:-}" ]; then
    echo "line_budget: $f has $n lines (budget $budget): split it, or add '$f <reason>' to $allow_file" >&2
    fail=1
  fi
done < <(find tensor nn udc train eval cli bench tests tools -type f \( -name '*.cpp' -o -name '*.h' \) | sort)

for f in "${!allowed[@]}"; do
  if [ ! -f "$f" ]; then
    echo "line_budget: $allow_file lists $f, which does not exist: remove the line" >&2
    fail=1
  elif [ "$(wc -l < "$f")" -le "$budget" ]; then
    echo "line_budget: $f is within the budget now ($(wc -l < "$f") lines): remove it from $allow_file" >&2
    fail=1
  fi
done
[ "$fail" -eq 0 ] && echo "line_budget: every .cpp/.h within $budget lines (${#allowed[@]} allowed over)"
exit "$fail"
