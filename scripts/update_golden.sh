#!/usr/bin/env bash
# Rewrites the golden files the tests compare against: the replay of
# Cli.RecordedReplayMatchesGoldenFile and the playthroughs of
# Playthroughs/Golden.* (src/experiment/golden_test.cc). Run it only when a
# change of behaviour is intended, and say in the commit why it changed.
# Usage: scripts/update_golden.sh [BUILD_DIR]   (default build/release)
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-build/release}
"$dir/keepout" play --attacker random --defender heuristic --trials 3 --seed 1 \
  --record tests/golden/replay_random_heuristic_seed1.jsonl >/dev/null
KEEPOUT_UPDATE_GOLDEN=1 "$dir/keepout_tests" --gtest_filter='Playthroughs/Golden.*' >/dev/null
wc -l tests/golden/*
