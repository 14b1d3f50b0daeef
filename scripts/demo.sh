#!/usr/bin/env bash
# The main job at demo scale: the rows of the report's Table 1 that can be run
# today. The learners (L) arrive with the learning issue; until then the table
# is played by the baseline agents: random (R) and the fixed heuristics (H).
set -euo pipefail
bin=${1:-build/release/keepout}
trials=${TRIALS:-5000}
seed=${SEED:-1}

echo "keepout: Table 1 layout with the baseline agents (report: L v L 0.42/0.58, L v R 0.48/0.52, R v L 0.39/0.61)"
echo "learning agents are not built yet; these are the random and heuristic rows, $trials trials each, seed $seed"
echo
for pair in "random random" "heuristic random" "random heuristic" "heuristic heuristic"; do
  set -- $pair
  "$bin" play --attacker "$1" --defender "$2" --trials "$trials" --seed "$seed"
  echo
done
