#!/usr/bin/env bash
# Kill-and-resume soak (docs/RELIABILITY.md): an experiment killed with SIGKILL
# at random moments, at least KILLS times, resumed after each kill, must end
# with an export identical to an uninterrupted run's (apart from the started_at
# and finished_at timestamps) and a database that passes PRAGMA integrity_check.
#
#   scripts/soak.sh [KILLS] [KEEPOUT]     (default 50 kills, build/release/keepout)
#
# Work goes to a temporary folder, removed at the end unless the soak fails.
set -euo pipefail
cd "$(dirname "$0")/.."
kills_wanted="${1:-50}"
keepout="${2:-build/release/keepout}"
[ -x "$keepout" ] || { echo "soak.sh: no $keepout (make release)" >&2; exit 2; }
work="$(mktemp -d /tmp/keepout-soak-XXXXXX)"

# many short runs of both protocols, with a sweep: a kill can land anywhere
cat > "$work/soak.toml" <<'TOML'
[experiment]
name = "soak"
seeds = 12
trials = 150
train_trials = 120
eval_trials = 60
block = 30
protocols = ["online", "train-eval"]
pairings = ["grawolf:random", "random:grawolf", "pg:heuristic", "sarsa:sarsa"]

[sweep]
"rules.time_limit_s" = [10, 20]
"reward.kind" = ["terminal", "shaped"]
TOML

strip_times() {  # the CSVs without their timestamp columns
  /usr/bin/python3 - "$1" <<'PY'
import csv, sys, pathlib
for name in ["experiments.csv", "cells.csv", "runs.csv", "blocks.csv", "summary.csv"]:
    rows = list(csv.reader(open(pathlib.Path(sys.argv[1]) / name)))
    drop = {i for i, h in enumerate(rows[0]) if h in ("started_at", "finished_at")}
    for r in rows:
        print(name, ",".join(v for i, v in enumerate(r) if i not in drop))
PY
}

echo "soak: the uninterrupted run"
start=$(date +%s)
"$keepout" experiment "$work/soak.toml" --db "$work/whole.db" --threads 2 >/dev/null 2>&1
whole_s=$(( $(date +%s) - start ))
"$keepout" export "$work/whole.db" --csv "$work/whole" >/dev/null
runs=$(grep -c . "$work/whole/runs.csv")
echo "soak: $((runs - 1)) runs in ${whole_s} s; now killing a run of the same at random moments"

kills=0
finished=0
resume=""
max_sleep_ms=$(( whole_s * 1000 / 10 + 150 ))
while [ "$finished" -eq 0 ]; do
  "$keepout" experiment "$work/soak.toml" --db "$work/killed.db" --threads 2 $resume >/dev/null 2>"$work/err" &
  pid=$!
  resume="--resume"
  if [ "$kills" -lt "$kills_wanted" ]; then
    sleep "$(awk -v m="$max_sleep_ms" -v r="$RANDOM" 'BEGIN { printf "%.3f", (r % m) / 1000 }')"
    if kill -KILL "$pid" 2>/dev/null; then
      wait "$pid" 2>/dev/null || true
      kills=$((kills + 1))
      stored=$(sqlite3 "$work/killed.db" "SELECT count(*) FROM runs" 2>/dev/null || echo 0)
      [ "$stored" -gt "${last_stored:-0}" ] && mid=$(( ${mid:-0} + 1 ))
      last_stored=$stored
      continue
    fi
  fi
  if wait "$pid"; then finished=1; else
    # finished between the sleep and the kill, or failed: say which
    grep -q . "$work/err" && { echo "soak: the resumed experiment failed:" >&2; cat "$work/err" >&2; exit 1; }
    finished=1
  fi
  if [ "$kills" -lt "$kills_wanted" ]; then
    # it finished before enough kills: start over with a fresh database
    echo "soak: finished after $kills kills; starting again to reach $kills_wanted" >&2
    rm -f "$work/killed.db" "$work/killed.db-wal" "$work/killed.db-shm"
    resume=""
    last_stored=0
    finished=0
    max_sleep_ms=$(( max_sleep_ms / 2 + 1 ))
    kills_wanted=$(( kills_wanted - kills )); kills_total=$(( ${kills_total:-0} + kills )); kills=0
  fi
done
kills_total=$(( ${kills_total:-0} + kills ))

integrity=$(sqlite3 "$work/killed.db" "PRAGMA integrity_check" 2>/dev/null ||
            /usr/bin/python3 -c "import sqlite3,sys; print(sqlite3.connect(sys.argv[1]).execute('PRAGMA integrity_check').fetchone()[0])" "$work/killed.db")
"$keepout" export "$work/killed.db" --csv "$work/killed" >/dev/null
if [ "$integrity" != "ok" ]; then
  echo "soak: FAILED: integrity_check says: $integrity (kept in $work)" >&2; exit 1
fi
if ! diff <(strip_times "$work/whole") <(strip_times "$work/killed") >"$work/diff"; then
  echo "soak: FAILED: the export differs from the uninterrupted run's (kept in $work):" >&2
  head -20 "$work/diff" >&2; exit 1
fi
echo "soak: $kills_total SIGKILLs (${mid:-0} of them after more runs were stored), each resumed; integrity_check ok;" \
     "the export equals the uninterrupted run's ($((runs - 1)) runs)"
rm -rf "$work"
