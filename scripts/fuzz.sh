#!/usr/bin/env bash
# Runs keepout's libFuzzer targets (fuzz/README.md).
#
#   scripts/fuzz.sh [TARGET|all] [SECONDS] [-- LIBFUZZER_OPTIONS...]
#
# SECONDS 0 means no time limit: give -runs=N after -- (the long runs of
# docs/RELIABILITY.md: scripts/fuzz.sh checkpoint 0 -- -runs=10000000).
# Builds the fuzzers in the asan preset's tree (clang, ASan, UBSan), replays
# every kept regression input (fuzz/regressions/TARGET/), then fuzzes each
# target for SECONDS (default 20) from its seed corpus (fuzz/corpus/TARGET/,
# and configs/ for the config target), as many targets at a time as there are
# cores (FUZZ_JOBS to change it). New corpus entries go to
# build/asan/fuzz/corpus/TARGET, so the checkout is never written; a crash is
# saved in build/asan/fuzz/crashes/TARGET/ and ends the script with an error:
# copy it into fuzz/regressions/TARGET/ once it is fixed. The last line of each
# run (executions, coverage) is printed, in the targets' order, and the run's
# output is kept in build/asan/fuzz/TARGET.log.
set -euo pipefail
cd "$(dirname "$0")/.."

targets=(config replay checkpoint store merge tiles nxt_encode nxt_decode ssl vision)
which="${1:-all}"
seconds="${2:-20}"
shift $(( $# > 2 ? 2 : $# ))
[ "${1:-}" = "--" ] && shift
extra=("$@")

if [ "$which" != "all" ]; then
  printf '%s\n' "${targets[@]}" | grep -qx "$which" || { echo "fuzz.sh: no target '$which'; targets: ${targets[*]}" >&2; exit 2; }
  targets=("$which")
fi

parallel="${FUZZ_JOBS:-$(nproc)}"
[[ "$parallel" =~ ^[1-9][0-9]*$ ]] || { echo "fuzz.sh: FUZZ_JOBS must be a positive integer (got '$parallel')" >&2; exit 2; }

out=build/asan/fuzz
cmake --preset asan >/dev/null
build_start=$(date +%s)
mkdir -p "$out"
cmake --build build/asan -j "$(nproc)" $(printf -- '--target fuzz_%s ' "${targets[@]}") >"$out/build.log" 2>&1 ||
  { tail -40 "$out/build.log" >&2; echo "fuzz.sh: the fuzz build failed ($out/build.log)" >&2; exit 1; }
echo "fuzz.sh: the fuzz build took $(( $(date +%s) - build_start )) s"

# a short-lived file beside it for the store target; leaks would end the run
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"

# one target: its regressions, then SECONDS of fuzzing; its report goes to
# $out/TARGET.report (printed in order at the end), and $out/TARGET.passed is
# written only when it passed, so that a run that died any other way fails
fuzz_one() {
  set +e
  local t="$1" bin="build/asan/fuzz_$1" work="$out/corpus/$1" crashes="$out/crashes/$1" log="$out/$1.log"
  local report="$out/$1.report" start execs cov max_len=65536 seeds=("fuzz/corpus/$1")
  mkdir -p "$work" "$crashes"
  : >"$report"
  rm -f "$out/$t.passed"
  [ "$t" = config ] && seeds+=(configs)
  # store: room for its 13 KiB seed database (at 256 KiB it ran five times slower)
  case "$t" in store) max_len=16384 ;; checkpoint) max_len=131072 ;; esac
  # every kept regression input, once: each must pass
  if compgen -G "fuzz/regressions/$t/*" >/dev/null; then
    "$bin" -runs=0 fuzz/regressions/"$t"/* >"$out/$t.regressions.log" 2>&1 ||
      { echo "fuzz.sh: $t: a kept regression input fails again ($out/$t.regressions.log)" >>"$report"; return; }
  fi
  start=$(date +%s)
  if "$bin" "$work" "${seeds[@]}" -max_total_time="$seconds" -max_len="$max_len" -timeout=10 -rss_limit_mb=4096 \
       -artifact_prefix="$crashes/" -print_final_stats=1 "${extra[@]}" >"$log" 2>&1; then
    execs=$(grep -m1 '^stat::number_of_executed_units' "$log" | awk '{print $2}')
    cov=$(grep -E '^#[0-9]+' "$log" | tail -1 | sed -E 's/.*cov: ([0-9]+).*ft: ([0-9]+).*corp: ([0-9]+).*/cov \1, features \2, corpus \3/')
    echo "fuzz $t: ${execs:-?} executions in $(( $(date +%s) - start )) s; $cov; no crash" >>"$report"
    touch "$out/$t.passed"
  elif grep -q "libFuzzer: run interrupted" "$log" && [ -z "$(ls -A "$crashes")" ]; then
    # stopped with SIGINT (a long run cut short): not a finding
    execs=$(grep -m1 '^stat::number_of_executed_units' "$log" | awk '{print $2}')
    echo "fuzz $t: interrupted after ${execs:-?} executions in $(( $(date +%s) - start )) s; no crash" >>"$report"
  else
    { echo "fuzz.sh: $t FOUND A CRASH ($log; input in $crashes/)"; tail -40 "$log"; } >>"$report"
  fi
}

# the targets side by side, one a core (each is one process on one core, so
# each still gets its SECONDS); FUZZ_JOBS=1 runs them one after another
trap 'kill $(jobs -p) 2>/dev/null; wait' INT TERM
running=0
for t in "${targets[@]}"; do
  if [ "$running" -ge "$parallel" ]; then wait -n || true; running=$((running - 1)); fi
  fuzz_one "$t" &
  running=$((running + 1))
done
wait

status=0
for t in "${targets[@]}"; do
  if [ -f "$out/$t.passed" ]; then cat "$out/$t.report"
  else cat "$out/$t.report" >&2; echo "fuzz.sh: $t did not pass" >&2; status=1; fi
done
exit $status
