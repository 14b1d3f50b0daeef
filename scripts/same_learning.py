#!/usr/bin/env python3
"""Do two builds of keepout learn the same? For a change that moves the
learners' rounding (a different summation order, a different e^x), curves
cannot be compared bit for bit; this compares them as measurements.

Runs `keepout train --json` for each pairing and seed with both binaries and
prints, per block of trials, each build's mean attacker win fraction over the
seeds with its 95% t interval, and the interval of the paired difference
(new - old, seed by seed). The builds agree on a block when that interval
holds 0. Exit status 1 if more blocks disagree than the 5% the intervals allow
by chance (at least one), 0 otherwise.

Usage: scripts/same_learning.py OLD_KEEPOUT NEW_KEEPOUT [--seeds 10]
         [--trials 20000] [--block 2000] [--jobs 2] [--pairing A:D ...]
         [--config FILE] [--set KEY=VALUE ...] [--json OUT]
"""
import argparse
import concurrent.futures
import json
import math
import os
import subprocess
import sys

# two-sided 95% t quantiles by degrees of freedom (1..30); beyond, 1.96
T95 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
       2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
       2.052, 2.048, 2.045, 2.042]


def interval(xs):
    n = len(xs)
    m = sum(xs) / n
    if n < 2:
        return m, float("nan")
    sd = math.sqrt(sum((x - m) ** 2 for x in xs) / (n - 1))
    t = T95[n - 2] if n - 2 < len(T95) else 1.96
    return m, t * sd / math.sqrt(n)


def run(binary, attacker, defender, seed, args):
    cmd = [binary, "train", "--attacker", attacker, "--defender", defender, "--trials", str(args.trials),
           "--block", str(args.block), "--seed", str(seed), "--json"]
    if args.config:
        cmd += ["--config", args.config]
    for s in args.set:
        cmd += ["--set", s]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    return [b["attacker_wins_fraction"] for b in json.loads(out)["curve"]]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("old")
    p.add_argument("new")
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--trials", type=int, default=20000)
    p.add_argument("--block", type=int, default=2000)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--pairing", action="append", default=[],
                   help="attacker:defender (default grawolf:grawolf, sarsa:pg, pg:sarsa)")
    p.add_argument("--config", help="a TOML config, passed to keepout train (e.g. configs/report.toml)")
    p.add_argument("--set", action="append", default=[], help="passed to keepout train")
    p.add_argument("--json", help="write the figures here")
    args = p.parse_args()
    if args.seeds < 2:
        p.error("--seeds must be at least 2 (an interval needs two)")
    pairings = [tuple(x.split(":", 1)) for x in (args.pairing or ["grawolf:grawolf", "sarsa:pg", "pg:sarsa"])]
    for pr in pairings:
        if len(pr) != 2 or not all(pr):
            p.error(f"--pairing must be attacker:defender, got {':'.join(pr)!r}")
    jobs = {}
    with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
        for a, d in pairings:
            for s in range(1, args.seeds + 1):
                for which, binary in (("old", args.old), ("new", args.new)):
                    jobs[(a, d, s, which)] = pool.submit(run, binary, a, d, s, args)
        curves = {k: f.result() for k, f in jobs.items()}
    report, blocks, disagree = [], 0, 0
    for a, d in pairings:
        print(f"{a} v {d}: attacker win fraction, {args.seeds} seeds (1..{args.seeds}), "
              f"{args.trials} trials in blocks of {args.block}")
        print(f"  {'trials':>7}  {'old':>15}  {'new':>15}  {'new - old':>17}")
        n_blocks = len(curves[(a, d, 1, "old")])
        for b in range(n_blocks):
            old = [curves[(a, d, s, "old")][b] for s in range(1, args.seeds + 1)]
            new = [curves[(a, d, s, "new")][b] for s in range(1, args.seeds + 1)]
            (mo, ho), (mn, hn) = interval(old), interval(new)
            md, hd = interval([y - x for x, y in zip(old, new)])
            same = abs(md) <= hd
            blocks += 1
            disagree += not same
            print(f"  {(b + 1) * args.block:>7}  {mo:.4f} ± {ho:.4f}  {mn:.4f} ± {hn:.4f}  "
                  f"{md:+.4f} ± {hd:.4f}{'' if same else '  *'}")
            report.append({"attacker": a, "defender": d, "trials": (b + 1) * args.block, "old": [mo, ho],
                           "new": [mn, hn], "difference": [md, hd], "same": same})
    allowed = max(1, math.floor(0.05 * blocks))
    print(f"{disagree} of {blocks} blocks with a difference whose 95% interval excludes 0 "
          f"(chance alone gives about {0.05 * blocks:.1f}; at most {allowed} allowed)")
    if args.json:
        with open(args.json + ".tmp", "w") as f:
            json.dump({"blocks": report, "disagree": disagree, "allowed": allowed}, f, indent=1)
        os.replace(args.json + ".tmp", args.json)
    return 1 if disagree > allowed else 0


if __name__ == "__main__":
    sys.exit(main())
