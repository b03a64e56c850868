#!/usr/bin/env bash
# Runs every libFuzzer target of tests/fuzz for SECONDS each (`make fuzz`; docs/robustness.md).
#   bash tests/fuzz/run.sh BUILD_DIR [SECONDS] [TARGET...]
# Seeds: the project's own writers (fuzz_seeds) plus, when present, small meshes of ../shared/data/meshes
# (copied at run time, never committed). Corpora grow in BUILD_DIR/fuzz/corpus/<target>; a crash, a
# sanitizer report, a hang (-timeout) or an allocation above -malloc_limit_mb leaves
# BUILD_DIR/fuzz/artifacts/<target>/crash-* (or timeout-*, oom-*) and makes the script exit 1.
# One line per target: executions survived, corpus size, result.
# FUZZ_TIMEOUT (default 30) is libFuzzer's -timeout, in wall-clock seconds: raise it for runs at the
# lowest priority on a loaded machine, where a starved process waits minutes for a core (a false
# "timeout" finding; every input here takes well under a second of CPU).
# FUZZ_ARGS: extra libFuzzer flags for every target, e.g. FUZZ_ARGS=-runs=500000 (stop after that many
# executions instead of SECONDS).
# -max_len is per target (max_len_of below; FUZZ_MAX_LEN overrides it for every target): a few times the
# largest seed, so that inputs stay cheap; the shared meshes are copied as seeds when they fit in it.
set -uo pipefail
build=${1:?usage: run.sh BUILD_DIR [SECONDS] [TARGET...]}
seconds=${2:-45}
shift $(( $# >= 2 ? 2 : 1 ))
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=(mesh_obj mesh_off mesh_ply mesh_stl udc checkpoint run_config pointcloud)
here=$(cd "$(dirname "$0")" && pwd)
max_len_of() {
  [ -n "${FUZZ_MAX_LEN:-}" ] && { echo "$FUZZ_MAX_LEN"; return; }
  case $1 in
    mesh_*) echo 16384 ;;
    *) echo 8192 ;;
  esac
}
bin=$build/tests/fuzz
work=$build/fuzz
mkdir -p "$work/seeds/run_config" "$work/corpus" "$work/artifacts" "$work/tmp"
"$bin/fuzz_seeds" "$work/seeds" || exit 1
[ -x "$bin/fuzz_seeds_nn" ] && { "$bin/fuzz_seeds_nn" "$work/seeds" || exit 1; }
shared=$here/../../../shared/data/meshes
if [ -d "$shared" ]; then
  for f in "$shared"/*; do
    ext=$(echo "${f##*.}" | tr 'A-Z' 'a-z')
    case $ext in obj|off|ply|stl) ;; *) continue ;; esac
    [ -f "$f" ] && [ "$(stat -c %s "$f")" -le "$(max_len_of "mesh_$ext")" ] && cp "$f" "$work/seeds/mesh_$ext/"
  done
fi
cp "$here"/../../configs/*.json "$work/seeds/run_config/" 2>/dev/null
status=0
for t in "${targets[@]}"; do
  if [ ! -x "$bin/fuzz_$t" ]; then printf '%-12s not built\n' "$t"; status=1; continue; fi
  mkdir -p "$work/corpus/$t" "$work/artifacts/$t"
  log=$work/$t.log
  TMPDIR=$work/tmp ASAN_OPTIONS=detect_leaks=0 OMP_NUM_THREADS=1 "$bin/fuzz_$t" "$work/corpus/$t" "$work/seeds/$t" \
    -max_total_time="$seconds" -timeout="${FUZZ_TIMEOUT:-30}" -rss_limit_mb=2048 -malloc_limit_mb=1024 -max_len="$(max_len_of "$t")" \
    -print_final_stats=1 -artifact_prefix="$work/artifacts/$t/" ${FUZZ_ARGS:-} > "$log" 2>&1
  rc=$?
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$')
  n=$(ls "$work/corpus/$t" | wc -l)
  if [ $rc -eq 0 ]; then result=ok; else result="FAILED (exit $rc, see $log)"; status=1; fi
  printf '%-12s %10s executions  %5d corpus files  %s\n' "$t" "${execs:-?}" "$n" "$result"
done
exit $status
