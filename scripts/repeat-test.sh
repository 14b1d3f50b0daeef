#!/usr/bin/env bash
# make test, as CI runs it (CI=true bash .ci/run), on fresh clones of this
# checkout's HEAD, RUNS times in a row; with --beside-loop, while a second
# ctest -j2 loop runs the release tests of another fresh clone on the same
# machine, so that the tests meet a loaded machine and a second test run.
# Prints each run's exit status, its stage times and its tests, and the loop's
# passes (a failed pass fails the script too; the pass cut short at the end is
# not counted); the logs stay in the folder it names. About 20 minutes a run on
# two cores, 30 beside the loop (docs/RELIABILITY.md, "Tests judge by events,
# not by time").
#
#   scripts/repeat-test.sh [--beside-loop] [RUNS]     (RUNS: 3 by default)
set -euo pipefail
src=$(cd "$(dirname "$0")/.." && pwd)
beside=false
if [ "${1:-}" = --beside-loop ]; then beside=true; shift; fi
runs="${1:-3}"
case "$runs" in
  '' | *[!0-9]* | 0) echo "repeat-test.sh: RUNS must be a whole number of at least 1, not '$runs'" >&2; exit 2 ;;
esac
work=$(mktemp -d "${TMPDIR:-/tmp}/keepout-repeat-XXXXXX")
commit=$(git -C "$src" rev-parse --short HEAD)
echo "repeat-test: $runs x make test of $commit on fresh clones$($beside && echo ', beside a ctest -j2 loop'); logs in $work"

loop_pid=""
stop_loop() {  # the loop and the ctest under way (its own process group: set -m)
  [ -n "$loop_pid" ] || return 0
  touch "$work/stop"
  kill -TERM -- "-$loop_pid" 2>/dev/null || true
  wait "$loop_pid" 2>/dev/null || true
  loop_pid=""
}
trap stop_loop EXIT
if $beside; then
  git clone -q "$src" "$work/loop"
  (cd "$work/loop" && make release >"$work/loop-build.log" 2>&1)
  set -m  # the loop in a process group of its own, so that stop_loop ends its ctest too
  (
    cd "$work/loop"
    i=0
    while [ ! -e "$work/stop" ]; do
      i=$((i + 1))
      if ctest --preset release -j2 >"$work/loop-$i.log" 2>&1; then r=0; else r=$?; fi
      echo "loop pass $i: exit $r, $(grep -E 'tests passed|tests failed' "$work/loop-$i.log" | tail -n 1)" >>"$work/loop.txt"
    done
  ) &
  loop_pid=$!
  set +m
fi

failed=0
for i in $(seq "$runs"); do
  dir="$work/run$i"
  git clone -q "$src" "$dir"
  start=$(date +%s)
  if (cd "$dir" && CI=true bash .ci/run) >"$work/run$i.log" 2>&1; then rc=0; else rc=$?; failed=$((failed + 1)); fi
  echo "run $i: exit $rc in $(( $(date +%s) - start )) s"
  grep -E '^stage |tests passed|tests failed' "$work/run$i.log" | sed 's/^/  /'
  rm -rf "$dir"
done
stop_loop
if $beside; then
  echo "the ctest -j2 loop beside it:"
  sed 's/^/  /' "$work/loop.txt"
  rm -rf "$work/loop"
fi
loop_failed=0
if $beside; then loop_failed=$(grep -vc ': exit 0,' "$work/loop.txt" || true); fi
echo "repeat-test: $((runs - failed)) of $runs runs passed$($beside && echo "; $loop_failed of the loop's passes failed")"
[ "$failed" -eq 0 ] && [ "$loop_failed" -eq 0 ]
