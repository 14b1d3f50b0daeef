#!/usr/bin/env bash
# Runs keepout's libFuzzer targets (fuzz/README.md).
#
#   scripts/fuzz.sh [TARGET|all] [SECONDS] [-- LIBFUZZER_OPTIONS...]
#
# SECONDS 0 means no time limit: give -runs=N after -- (the long runs of
# docs/RELIABILITY.md: scripts/fuzz.sh checkpoint 0 -- -runs=10000000).
# Builds the fuzz preset (clang, ASan, UBSan), replays every kept regression
# input (fuzz/regressions/TARGET/), then fuzzes each target for SECONDS
# (default 20) from its seed corpus (fuzz/corpus/TARGET/, and configs/ for the
# config target). New corpus entries go to build/fuzz/corpus/TARGET, so the
# checkout is never written; a crash is saved in build/fuzz/crashes/TARGET/
# and ends the script with an error: copy it into fuzz/regressions/TARGET/
# once it is fixed. The last line of each run (executions, coverage) is
# printed, and kept in build/fuzz/TARGET.log.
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

cmake --preset fuzz >/dev/null
build_start=$(date +%s)
cmake --build --preset fuzz -j "$(nproc)" $(printf -- '--target fuzz_%s ' "${targets[@]}") >/dev/null
echo "fuzz.sh: the fuzz build took $(( $(date +%s) - build_start )) s"

# a short-lived file beside it for the store target; leaks would end the run
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"

status=0
for t in "${targets[@]}"; do
  bin="build/fuzz/fuzz_$t"
  work="build/fuzz/corpus/$t"
  crashes="build/fuzz/crashes/$t"
  mkdir -p "$work" "$crashes"
  seeds=("fuzz/corpus/$t")
  [ "$t" = config ] && seeds+=(configs)
  max_len=65536
  # store: room for its 13 KiB seed database (at 256 KiB it ran five times slower)
  case "$t" in store) max_len=16384 ;; checkpoint) max_len=131072 ;; esac
  # every kept regression input, once: each must pass
  if compgen -G "fuzz/regressions/$t/*" >/dev/null; then
    "$bin" -runs=0 fuzz/regressions/"$t"/* >"build/fuzz/$t.regressions.log" 2>&1 ||
      { echo "fuzz.sh: $t: a kept regression input fails again (build/fuzz/$t.regressions.log)" >&2; status=1; continue; }
  fi
  start=$(date +%s)
  if "$bin" "$work" "${seeds[@]}" -max_total_time="$seconds" -max_len="$max_len" -timeout=10 -rss_limit_mb=4096 \
       -artifact_prefix="$crashes/" -print_final_stats=1 "${extra[@]}" >"build/fuzz/$t.log" 2>&1; then
    execs=$(grep -m1 '^stat::number_of_executed_units' "build/fuzz/$t.log" | awk '{print $2}')
    cov=$(grep -E '^#[0-9]+' "build/fuzz/$t.log" | tail -1 | sed -E 's/.*cov: ([0-9]+).*ft: ([0-9]+).*corp: ([0-9]+).*/cov \1, features \2, corpus \3/')
    echo "fuzz $t: ${execs:-?} executions in $(( $(date +%s) - start )) s; $cov; no crash"
  elif grep -q "libFuzzer: run interrupted" "build/fuzz/$t.log" && [ -z "$(ls -A "$crashes")" ]; then
    # stopped with SIGINT (a long run cut short): not a finding
    execs=$(grep -m1 '^stat::number_of_executed_units' "build/fuzz/$t.log" | awk '{print $2}')
    echo "fuzz $t: interrupted after ${execs:-?} executions in $(( $(date +%s) - start )) s; no crash" >&2
    status=1
  else
    echo "fuzz.sh: $t FOUND A CRASH (build/fuzz/$t.log; input in $crashes/)" >&2
    tail -40 "build/fuzz/$t.log" >&2
    status=1
  fi
done
exit $status
