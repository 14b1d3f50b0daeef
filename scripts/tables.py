#!/usr/bin/python3
"""Markdown tables of a finished experiment, for docs/RESULTS.md.

Reads `keepout experiment FILE [--config GAME] --resume --json` (which runs
nothing when every run is in the database) and prints one table per protocol
and pairing: the last sweep axis across, the others down; each cell the mean
attacker win fraction over the seeds, and the largest 95% half-width below.

usage: scripts/tables.py [KEEPOUT] -- EXPERIMENT-ARGS...
  e.g. scripts/tables.py -- configs/fig7_speed.toml --config configs/report.toml
"""
import json
import subprocess
import sys


def main():
    argv = sys.argv[1:]
    keepout = "build/release/keepout"
    if argv and argv[0] != "--":
        keepout = argv.pop(0)
    if argv and argv[0] == "--":
        argv.pop(0)
    out = subprocess.run([keepout, "experiment"] + argv + ["--resume", "--json"], check=True,
                         capture_output=True, text=True).stdout
    d = json.loads(out)
    groups = {}
    for c in d["cells"]:
        key = (c["protocol"], c["attacker"], c["defender"])
        groups.setdefault(key, []).append(c)
    for (protocol, att, dfn), cells in groups.items():
        rows, cols, val, hw = [], [], {}, 0.0
        for c in cells:
            down = " ".join(c["grid"][:-1]) or "-"
            across = c["grid"][-1] if c["grid"] else "-"
            if down not in rows:
                rows.append(down)
            if across not in cols:
                cols.append(across)
            lo, hi = c["attacker_win_ci95"]
            val[(down, across)] = c["attacker_win_mean"]
            hw = max(hw, (hi - lo) / 2)
        print(f"\n{protocol}, {att} v {dfn} ({cells[0]['runs']} seeds a cell, {cells[0]['trials'] // cells[0]['runs']} "
              f"trials a run; half-widths at most {hw:.3f})\n")
        print("| | " + " | ".join(cols) + " |")
        print("|---|" + "---|" * len(cols))
        for r in rows:
            print(f"| {r} | " + " | ".join(f"{val[(r, c)]:.3f}" if (r, c) in val else "" for c in cols) + " |")


if __name__ == "__main__":
    main()
