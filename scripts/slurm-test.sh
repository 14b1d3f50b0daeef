#!/usr/bin/env bash
# The Slurm path end to end, on a one-node cluster on this machine
# (scripts/slurm-local.sh; docs/CLUSTER.md): an experiment submitted as a job
# array of shards and a merge job, checked against the same experiment run
# locally; then a task killed while it runs, resubmitted alone, and the merge
# completing. Part of `make test`; needs root (it starts Slurm's daemons).
set -euo pipefail
cd "$(dirname "$0")/.."
keepout="$PWD/build/release/keepout"
[ -x "$keepout" ] || { echo "slurm-test.sh: build first (make release)" >&2; exit 1; }
# its failure stops the test here (eval of an empty output would not)
started=$(scripts/slurm-local.sh start) || { echo "slurm-test.sh: the local Slurm cluster did not start" >&2; exit 1; }
eval "$started"
work="$(mktemp -d)"
trap 'scripts/slurm-local.sh stop; rm -rf "$work"' EXIT
experiment=(configs/table1.toml --quick --set experiment.quick_seeds=2)

wait_for() {  # a file, or a job leaving the queue: up to $2 seconds
  for _ in $(seq $(( $2 * 5 ))); do eval "$1" && return 0; sleep 0.2; done
  echo "slurm-test.sh: timed out waiting for: $1" >&2
  squeue >&2 || true
  tail -n 20 "$work"/*.log >&2 || true
  return 1
}
same_results() {  # two databases' exports, equal but for the timestamps
  mkdir -p "$work/x" "$work/y"
  "$keepout" export "$1" --csv "$work/x" >/dev/null
  "$keepout" export "$2" --csv "$work/y" >/dev/null
  for t in cells blocks summary; do cmp "$work/x/$t.csv" "$work/y/$t.csv"; done
  cmp <(cut -d, -f1-16 "$work/x/runs.csv") <(cut -d, -f1-16 "$work/y/runs.csv")
  cut -d, -f1-3,5-10 "$work/x/experiments.csv" | cmp - <(cut -d, -f1-3,5-10 "$work/y/experiments.csv")
}

start=$(date +%s)
"$keepout" experiment "${experiment[@]}" --db "$work/local.db" --threads 2 >/dev/null 2>&1

# 1. the array and the merge job
"$keepout" experiment "${experiment[@]}" --db "$work/a.db" --slurm --shards 4 --cpus-per-task 1 --submit
wait_for '[ -f "$work/a.db" ]' 120
same_results "$work/local.db" "$work/a.db"
echo "slurm-test: 4 shards as array tasks, merged by the merge job: the same results as the local run"

# 2. a task killed while it runs, resubmitted alone
out=$("$keepout" experiment "${experiment[@]}" --db "$work/b.db" --slurm --shards 3 --cpus-per-task 1 \
        --max-parallel 1 --submit)
array=$(sed -n 's/^submitted: array job \([0-9]*\).*merge job \([0-9]*\).*/\1/p' <<<"$out")
merge=$(sed -n 's/^submitted: array job \([0-9]*\).*merge job \([0-9]*\).*/\2/p' <<<"$out")
# cancelled once it has saved a run (an event, not a sleep: the task still has
# most of its runs to do, whatever the machine's load)
saved() { sqlite3 "$1" 'SELECT count(*) FROM runs' 2>/dev/null || echo 0; }
wait_for '[ -n "$(squeue -h -j "${array}_0" -t R -o %i 2>/dev/null)" ] && [ "$(saved "$work/b.shard-0-of-3.db")" -ge 1 ]' 120
scancel "${array}_0"
wait_for '[ -z "$(squeue -h -j "$array" -o %i 2>/dev/null)" ]' 120  # the other tasks finish
# the merge job waits for a dependency that cannot be met now; cancel it
scancel "$merge" || true
if "$keepout" merge "$work/b-early.db" "$work"/b.shard-{0,1,2}-of-3.db 2>"$work/early.txt"; then
  echo "slurm-test.sh: the merge should have found shard 0 unfinished" >&2; exit 1
fi
grep -q "the shards not finished: 0" "$work/early.txt"
"$keepout" experiment "${experiment[@]}" --db "$work/b.db" --slurm --shards 3 --cpus-per-task 1 --force >/dev/null  # the scripts again (they exist: --force)
again=$(sbatch --parsable --array=0 "$work/b.sbatch")
sbatch --parsable --dependency=afterok:"$again" "$work/b.merge.sbatch" >/dev/null
wait_for '[ -f "$work/b.db" ]' 120
same_results "$work/local.db" "$work/b.db"
echo "slurm-test: a task killed while running, resubmitted alone; the merge completes: the same results ($(( $(date +%s) - start )) s)"
