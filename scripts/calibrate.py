#!/usr/bin/python3
"""The sensitivity of Keepout's outcome to the quantities the report leaves open.

Each invented quantity is swept alone around a base game, and every point is
played with the floor agents (random, still, heuristic) in the pairings the
report's two stated facts are about:
  (a) at equal speeds a defender standing still in the attacker's path wins
      most trials against a random attacker (attacker wins < 0.5);
  (b) at the report's 15:10 speeds random v random is fair (0.40-0.60).
Prints a Markdown table (docs/MODEL.md, "Calibration") of attacker win
fractions with the trial count and seed; each cell is one run of TRIALS trials
(a 95% Wilson interval is about +-0.015 at 4000 trials).

usage: scripts/calibrate.py [KEEPOUT] [--trials N] [--seed S] [--config FILE]
"""
import argparse
import json
import subprocess
import sys

PAIRINGS = [  # (label, attacker, defender, equal speeds?)
    ("R v R", "random", "random", False),
    ("R v S, equal speeds", "random", "still", True),
    ("R v S", "random", "still", False),
    ("H v H", "heuristic", "heuristic", False),
    ("H v R", "heuristic", "random", False),
    ("R v H", "random", "heuristic", False),
]

SWEEPS = [  # (key, values)
    ("start.angular_separation_deg", ["[0.0, 180.0]", "[0.0, 90.0]", "[0.0, 45.0]", "[0.0, 20.0]", "[0.0, 0.0]"]),
    ("start.defender_distance_fraction", ["[0.0, 1.0]", "[0.3, 0.9]", "[0.5, 0.9]"]),
    ("arena.zone_radius_mm", ["150", "200", "300", "500"]),
    ("robots.radius_mm", ["60", "90", "120"]),
    ("timing.decision_period_s", ["0.05", "0.1", "0.2"]),
]


def play(keepout, attacker, defender, sets, trials, seed, config):
    cmd = [keepout, "play", "--attacker", attacker, "--defender", defender, "--trials", str(trials),
           "--seed", str(seed), "--json"]
    if config:
        cmd += ["--config", config]
    for s in sets:
        cmd += ["--set", s]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out)["attacker_wins_fraction"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("keepout", nargs="?", default="build/release/keepout")
    ap.add_argument("--trials", type=int, default=4000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--config", default="")
    a = ap.parse_args()
    print(f"attacker win fraction, {a.trials} trials a cell, seed {a.seed}"
          f"{', base ' + a.config if a.config else ', base: the open game'}; 'equal speeds': both at the "
          "defender's speed\n")
    print("| key | value | " + " | ".join(p[0] for p in PAIRINGS) + " |")
    print("|---|---|" + "---|" * len(PAIRINGS))
    for key, values in SWEEPS:
        for v in values:
            row = []
            for _, att, dfn, equal in PAIRINGS:
                sets = [f"{key}={v}"]
                if equal:
                    sets.append("attacker.max_speed_mm_s=1000")
                try:
                    row.append(f"{play(a.keepout, att, dfn, sets, a.trials, a.seed, a.config):.3f}")
                except subprocess.CalledProcessError as e:
                    row.append("error")
                    print(e.stderr, file=sys.stderr)
            print(f"| `{key}` | {v} | " + " | ".join(row) + " |", flush=True)


if __name__ == "__main__":
    main()
