"""keepout plot: draws a results database, or a learning curve (run by `keepout plot`, Debian's
python3-matplotlib).

argv: --curve CSV OUT WIDTH_PX HEIGHT_PX FORMAT: a learning curve, the curve.csv that `keepout train
--save DIR` and keepout.deep write (block, trials, block_trials, attacker_wins, attacker_win_fraction,
ci95_lo, ci95_hi, seconds, and frozen_sample, frozen_greedy where evaluated): the training wins of each
block with their 95% Wilson interval, and the frozen evaluations.

argv: DIR DB OUT WIDTH_PX HEIGHT_PX [FORMAT: png, svg or pdf]. DIR holds what `keepout export` writes
(experiments.csv, cells.csv, runs.csv, blocks.csv) and config.toml, the first
experiment's config; DB is named in messages only, the database is read by
keepout alone. keepout plot passes a temporary for OUT and renames it when this
script succeeds.
No sweep, or one axis of up to three values: attacker win fractions per cell
with 95% intervals (and the report's figures), beside the learning curves in
small multiples (a row of panels per protocol, a column per value of the axis,
a colour per pairing, one legend). One longer sweep axis: a line per pairing. Two:
a heat map per pairing and protocol. Three: heat maps over the two longest
axes, one panel per value of the shortest.
"""
import csv
import math
import os
import sys
import tomllib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

T975 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042]


def t975(df):
    return T975[df - 1] if df <= 30 else 1.959964 + 2.5 / df


def mean_ci(xs):
    n = len(xs)
    if n == 0:
        return float("nan"), 0.0
    m = sum(xs) / n
    if n < 2:
        return m, 0.0
    var = sum((x - m) ** 2 for x in xs) / (n - 1)
    return m, t975(n - 1) * math.sqrt(var / n)


def parse_grid(text):
    out = []
    for part in filter(None, (p.strip() for p in text.split(";"))):
        key, _, value = part.partition("=")
        out.append((key, value))
    return out


# a config key in words, with its unit (docs/MODEL.md)
KEY_WORDS = {
    "reward.kind": "reward",
    "attacker.max_speed_mm_s": "attacker's top speed (mm/s)",
    "defender.max_speed_mm_s": "defender's top speed (mm/s)",
    "start.angular_separation_deg": "angle between the starts (degrees)",
    "rules.time_limit_s": "time limit (s)",
    "learner.attacker.alpha": "attacker's α",
    "learner.defender.alpha": "defender's α",
}
UNITS = (("_mm_s", "mm/s"), ("_deg", "degrees"), ("_mm", "mm"), ("_s", "s"))


def key_words(key):
    if key in KEY_WORDS:
        return KEY_WORDS[key]
    name = key.rsplit(".", 1)[-1]
    for suffix, unit in UNITS:
        if name.endswith(suffix):
            return f"{key[: -len(suffix)].replace('_', ' ')} ({unit})"
    return key.replace("_", " ")


def value_words(value):
    """a grid value as a label: no TOML quotes, a [min, max] range of one value as that value"""
    v = value.strip().strip("'\"")
    if v.startswith("[") and v.endswith("]"):
        parts = [p.strip() for p in v[1:-1].split(",")]
        if len(parts) == 2 and parts[0] == parts[1]:
            return parts[0]
    return v


def fitted_ylim(ax, lows, highs):
    """a y range fitted to the data (and the 0.5 line), within [0, 1]"""
    lo = min([0.5] + [x for x in lows if not math.isnan(x)])
    hi = max([0.5] + [x for x in highs if not math.isnan(x)])
    pad = max(0.03, 0.08 * (hi - lo))
    ax.set_ylim(max(0.0, lo - pad), min(1.0, hi + pad))
    ax.axhline(0.5, color="grey", lw=0.5, ls="--")


def read_table(folder, name):
    with open(os.path.join(folder, f"{name}.csv"), newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


CURVE_COLUMNS = ("trials", "attacker_win_fraction", "ci95_lo", "ci95_hi")


def curve(path, out, width, height, fmt):
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except (OSError, UnicodeDecodeError) as e:
        sys.exit(f"{path}: cannot read the curve: {e}")
    columns = rows[0].keys() if rows else []
    missing = [c for c in CURVE_COLUMNS if c not in columns]
    if not rows or missing:
        sys.exit(f"{path}: not a learning curve: {'no rows' if not rows else 'no column ' + ', '.join(missing)} "
                 "(expected the curve.csv of keepout train --save or keepout.deep train --save)")
    try:
        col = {c: [float(r[c]) for r in rows] for c in columns if c in CURVE_COLUMNS + ("frozen_sample", "frozen_greedy")}
    except (TypeError, ValueError):
        sys.exit(f"{path}: a value that is not a number in the columns {', '.join(CURVE_COLUMNS)}")
    dpi = 100
    fig, ax = plt.subplots(figsize=(width / dpi, height / dpi), dpi=dpi)
    x = col["trials"]
    ax.fill_between(x, col["ci95_lo"], col["ci95_hi"], alpha=0.25, label="95% Wilson interval")
    ax.plot(x, col["attacker_win_fraction"], marker="o", label="training (each block's wins)")
    for key, words in (("frozen_sample", "frozen, sampled"), ("frozen_greedy", "frozen, greedy")):
        if key in col:
            ax.plot(x, col[key], marker="s", linestyle="--", label=words)
    ax.set_xlabel("trials")
    ax.set_ylabel("attacker win fraction")
    ax.set_ylim(0, 1)
    ax.set_title(os.path.basename(os.path.dirname(os.path.abspath(path))) + "/" + os.path.basename(path), fontsize=9)
    ax.legend(fontsize=8)
    try:
        fig.savefig(out, dpi=dpi, format=fmt)
    except OSError as e:
        sys.exit(f"{out}: cannot write the plot: {e.strerror or e}")


def main():
    if sys.argv[1] == "--curve":
        return curve(sys.argv[2], sys.argv[3], int(sys.argv[4]), int(sys.argv[5]), sys.argv[6])
    folder, db, out, width, height = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), int(sys.argv[5])
    fmt = sys.argv[6] if len(sys.argv) > 6 else "png"
    experiments = read_table(folder, "experiments")
    if not experiments:
        sys.exit(f"{db}: no experiment in this database")
    exp_id, name, quick = experiments[0]["experiment"], experiments[0]["name"], experiments[0]["quick"] == "1"
    with open(os.path.join(folder, "config.toml"), "rb") as f:
        config = tomllib.load(f)
    e = config.get("experiment", {})
    for role in ("attacker", "defender"):  # a swept α may be a multiple of its learner's alpha_scale
        scale = config.get("learner", {}).get(role, {}).get("alpha_scale")
        if scale is not None and scale != 1:
            KEY_WORDS[f"learner.{role}.alpha"] = f"{role}'s α (× {scale:g})"
    report = dict(zip(e.get("pairings", []), e.get("report_attacker_wins", [])))
    report_grid = e.get("report_grid", "")

    mine = lambda table: [r for r in read_table(folder, table) if r["experiment"] == exp_id]  # noqa: E731
    cells = {}
    for r in mine("cells"):
        cells[int(r["cell"])] = dict(attacker=r["attacker"], defender=r["defender"], protocol=r["protocol"],
                                     grid=parse_grid(r["grid"]), grid_text=r["grid"], fractions=[])
    for r in mine("runs"):
        cells[int(r["cell"])]["fractions"].append(int(r["attacker_wins"]) / int(r["trials"]))
    if not any(c["fractions"] for c in cells.values()):
        sys.exit(f"{db}: no finished runs to plot")

    axes = []
    for c in cells.values():
        for i, (k, v) in enumerate(c["grid"]):
            if len(axes) <= i:
                axes.append((k, []))
            if v not in axes[i][1]:
                axes[i][1].append(v)
    # an unfinished experiment (or one shard of it) says so, and so does each cell short of its runs
    planned = int(experiments[0]["seeds"])
    done, total = sum(len(c["fractions"]) for c in cells.values()), planned * len(cells)
    title = f"{name}{' (--quick)' if quick else ''}: attacker win fraction"
    if done < total:
        title += f" (NOT COMPLETE: {done} of {total} runs)"
    short = lambda c: f" ({len(c['fractions'])} of {planned} runs)" if len(c["fractions"]) < planned else ""  # noqa: E731
    dpi = 100
    fig = plt.figure(figsize=(width / dpi, height / dpi), dpi=dpi, layout="constrained")
    base = lambda c: f"{c['protocol']} {c['attacker']} v {c['defender']}"  # noqa: E731
    label = lambda c: base(c) + short(c)  # noqa: E731
    x = experiments[0]
    protocols = {c["protocol"] for c in cells.values()}
    scale = []
    if "online" in protocols:
        scale.append(f"online: {x['trials']} trials a run from scratch")
    if "train-eval" in protocols:
        scale.append(f"train-eval: {x['train_trials']} learning trials, then {x['eval_trials']} frozen")
    caption = f"{planned} seeds a cell; {'; '.join(scale)}; intervals: 95% Student t over the seeds"

    if not axes or (len(axes) == 1 and len(axes[0][1]) <= 3):
        # a short single axis reads better as bars and curves than as a line
        if axes:
            label = lambda c: f"{c['protocol']} {c['attacker']} v {c['defender']}, " + ", ".join(  # noqa: E731
                f"{key_words(k)} = {value_words(v)}" for k, v in c["grid"]) + short(c)
        rows = max(1, len({c["protocol"] for c in cells.values()}))
        # the sweep's values (in the config's order): a column of curve panels each
        values = [""] if not axes else [f"{axes[0][0]}={v}" for v in axes[0][1]]
        # the bars, the curves and, beside them, one legend for every curve panel
        grid = fig.add_gridspec(rows, 2 + len(values), width_ratios=[1.25] + [1.6 / len(values)] * len(values) + [0.45])
        ax = fig.add_subplot(grid[:, 0])
        # top to bottom: the sweep's values in the config's order, then protocol and pairing
        rank = lambda c: tuple(axes[i][1].index(v) for i, (_, v) in enumerate(c["grid"]))  # noqa: E731
        order = sorted(cells.values(), key=lambda c: (rank(c), c["protocol"], c["attacker"], c["defender"]))
        ms = [mean_ci(c["fractions"]) for c in order]
        shown_report = False
        ys = range(len(order))
        ax.barh(list(ys), [m for m, _ in ms], xerr=[h for _, h in ms], color="#3a7", capsize=3)
        for y, c in zip(ys, order):
            r = report.get(f"{c['attacker']}:{c['defender']}")
            at_point = not report_grid or report_grid in [f"{k}={v}" for k, v in c["grid"]]
            if r is not None and not math.isnan(r) and at_point:
                ax.plot([r], [y], "kD")
                shown_report = True
        ax.set_yticks(list(ys), [label(c) for c in order], fontsize=8)
        ax.invert_yaxis()
        ax.set_xlim(0, 1)
        ax.axvline(0.5, color="grey", lw=0.5)
        ax.set_xlabel("attacker win fraction (mean of seeds, 95% t)")
        ax.set_title("per cell" + (" (◆ the report's figure)" if shown_report else ""), fontsize=9)
        # learning curves in small multiples: a row per protocol, a column per
        # value of the sweep axis, a colour per pairing (one legend for all)
        curves = {}
        for b in mine("blocks"):
            if b["phase"] not in ("online", "train"):  # the frozen evaluations are not learning
                continue
            trials = int(b["trials"])
            curves.setdefault(int(b["cell"]), {}).setdefault(int(b["first_trial"]) + trials, []).append(
                int(b["attacker_wins"]) / trials)
        pairing = lambda c: f"{c['attacker']} v {c['defender']}"  # noqa: E731
        pairings = sorted({pairing(cells[c]) for c in curves})
        colour = {p: plt.get_cmap("tab10" if len(pairings) <= 10 else "tab20")(i) for i, p in enumerate(pairings)}
        protocols = [p for p in ("online", "train-eval") if any(cells[c]["protocol"] == p for c in curves)]
        for row, protocol in enumerate(protocols):
            spans = [x for cell, points in curves.items() if cells[cell]["protocol"] == protocol for x in points]
            lows, highs, panels = [], [], []
            for col, value in enumerate(values):
                ax2 = fig.add_subplot(grid[row, 1 + col], sharey=panels[0] if panels else None)
                panels.append(ax2)
                for cell, points in sorted(curves.items()):
                    c = cells[cell]
                    if c["protocol"] != protocol or c["grid_text"] != value:
                        continue
                    xs = sorted(points)
                    mh = [mean_ci(points[x]) for x in xs]
                    ax2.plot(xs, [a for a, _ in mh], color=colour[pairing(c)], lw=1.1)
                    ax2.fill_between(xs, [a - h for a, h in mh], [a + h for a, h in mh], color=colour[pairing(c)],
                                     alpha=0.15, lw=0)
                    lows += [a - h for a, h in mh]
                    highs += [a + h for a, h in mh]
                if spans and max(spans) >= 10 * min(spans):  # a log axis only over decades
                    ax2.set_xscale("log")
                ax2.set_xlabel("trials (learning)" if protocol == "train-eval" else "trials", fontsize=8)
                ax2.tick_params(labelsize=7)
                if col == 0:
                    ax2.set_ylabel("attacker win fraction per block", fontsize=7)
                else:
                    ax2.tick_params(labelleft=False)
                where = ", ".join(f"{key_words(k)} = {value_words(v)}" for k, v in parse_grid(value))
                ax2.set_title(f"{protocol}{', ' + where if where else ''}", fontsize=8)
            fitted_ylim(panels[0], lows, highs)  # shared by the row
            for ax2 in panels[1:]:
                ax2.axhline(0.5, color="grey", lw=0.5, ls="--")
        if protocols:
            lax = fig.add_subplot(grid[:, -1])
            lax.axis("off")
            lax.legend(handles=[Line2D([], [], color=colour[p], lw=2, label=p) for p in pairings], loc="center left",
                       fontsize=7, frameon=False, title="learning curves, 95% bands:\nattacker v defender",
                       title_fontsize=7)
    elif len(axes) == 1:
        ax = fig.add_subplot(1, 1, 1)
        key, values = axes[0]
        groups, lows, highs = {}, [], []
        for c in cells.values():
            groups.setdefault(base(c), {})[c["grid"][0][1]] = mean_ci(c["fractions"]) + (short(c),)
        for g, pts in groups.items():
            xs = [v for v in values if v in pts and not math.isnan(pts[v][0])]
            at = [values.index(v) for v in xs]  # each point over its own value, when a group lacks some
            m = [pts[v][0] for v in xs]
            h = [pts[v][1] for v in xs]
            ax.errorbar(at, m, yerr=h, capsize=3, marker="o", label=g)
            lows += [a - b for a, b in zip(m, h)]
            highs += [a + b for a, b in zip(m, h)]
            for a, v in zip(at, xs):
                if pts[v][2]:
                    ax.annotate(pts[v][2].strip(" ()"), (a, pts[v][0]), fontsize=6, xytext=(4, 4),
                                textcoords="offset points")
        ax.set_xticks(range(len(values)), [value_words(v) for v in values], fontsize=8)
        ax.set_xlabel(key_words(key))
        fitted_ylim(ax, lows, highs)
        ax.set_ylabel("attacker win fraction (mean of seeds, 95% t)")
        ax.legend(fontsize=7)
    else:
        order = sorted(range(len(axes)), key=lambda i: len(axes[i][1]))
        panel_axes = order[:-2]
        yi, xi = order[-2], order[-1]
        panels = {}
        for c in cells.values():
            pkey = (base(c),) + tuple(c["grid"][i][1] for i in panel_axes)
            panels.setdefault(pkey, {})[(c["grid"][yi][1], c["grid"][xi][1])] = (mean_ci(c["fractions"])[0], short(c))
        n = len(panels)
        cols = min(n, 3)
        rows = math.ceil(n / cols)
        fs = 9 if n <= 2 else 7  # a few large panels take larger text
        # panels in the order of the config's values ((a) terminal before (b) shaped), not alphabetical
        rank = lambda pkey: (pkey[0],) + tuple(axes[i][1].index(v) for i, v in zip(panel_axes, pkey[1:]))  # noqa: E731
        for p, (pkey, vals) in enumerate(sorted(panels.items(), key=lambda kv: rank(kv[0]))):
            ax = fig.add_subplot(rows, cols, p + 1)
            ys, xs = axes[yi][1], axes[xi][1]
            grid = [[vals.get((y, x), (float("nan"), ""))[0] for x in xs] for y in ys]
            im = ax.imshow(grid, origin="lower", vmin=0, vmax=1, cmap="RdYlGn", aspect="auto")
            for r, y in enumerate(ys):
                for q, x in enumerate(xs):
                    # a cell short of its runs is starred; one with none is left blank
                    if not math.isnan(grid[r][q]):
                        star = "*" if vals[(y, x)][1] else ""
                        ax.text(q, r, f"{grid[r][q]:.2f}{star}", ha="center", va="center",
                                fontsize=fs if len(xs) <= 8 else fs - 1)
            ax.set_xticks(range(len(xs)), [value_words(v) for v in xs], fontsize=fs, rotation=30 if len(xs) > 8 else 0)
            ax.set_yticks(range(len(ys)), [value_words(v) for v in ys], fontsize=fs)
            ax.set_xlabel(key_words(axes[xi][0]), fontsize=fs + 1)
            ax.set_ylabel(key_words(axes[yi][0]), fontsize=fs + 1)
            extra = ", ".join(f"({'abcdefgh'[axes[i][1].index(v)]}) {key_words(axes[i][0])}: {value_words(v)}"
                              for i, v in zip(panel_axes, pkey[1:]))
            ax.set_title(pkey[0] + (f"\n{extra}" if extra else ""), fontsize=8)
        fig.colorbar(im, ax=fig.axes, shrink=0.8, label="attacker win fraction" + (
            f" (* fewer than {planned} runs)" if done < total else ""))
    fig.suptitle(f"{title}\n{caption}", fontsize=9)
    try:
        fig.savefig(out, dpi=dpi, format=fmt)
    except OSError as e:
        sys.exit(f"{out}: cannot write the plot: {e.strerror or e}")


if __name__ == "__main__":
    main()
