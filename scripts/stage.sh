#!/usr/bin/env bash
# Runs one stage of make test and says how long it took, so that every CI log
# carries the stage times (docs/RELIABILITY.md):  scripts/stage.sh NAME CMD...
set -uo pipefail
name="$1"
shift
start=$(date +%s)
"$@"
status=$?
echo "stage $name: $(( $(date +%s) - start )) s (exit $status)"
exit "$status"
