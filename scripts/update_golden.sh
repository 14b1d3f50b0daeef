#!/usr/bin/env bash
# Rewrites the golden replay that tests/cli_test compares against. Run it only
# when a change of behaviour is intended, and say in the commit why it changed.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${1:-build/release/keepout}
"$bin" play --attacker random --defender heuristic --trials 3 --seed 1 \
  --record tests/golden/replay_random_heuristic_seed1.jsonl >/dev/null
wc -l tests/golden/replay_random_heuristic_seed1.jsonl
