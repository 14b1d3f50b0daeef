#!/usr/bin/python3
"""The studies behind docs/RESULTS.md: floors, learning curves, ceilings, WoLF
and the learner options, in both games (the open game and configs/report.toml).

Every number is a measurement: each job is one `keepout` command with its seed,
its JSON output is kept under OUT/<study>/<job>.json (written atomically, so an
interrupted study loses nothing finished and a rerun skips what is there), and
the summaries give means over seeds with 95% Student-t intervals (or 95% Wilson
intervals for single runs).

usage: scripts/study.py [--keepout BIN] [--out DIR] [--jobs N] [--seeds N] STUDY...
studies: floors curves ceilings oracle heuristic wolf selfplay matrix options deep deep-selfplay all
  (curves and ceilings need floors; summaries: `summary`, and `deep-summary` for the deep
  baselines; plots: `plots`, `deep-plots`)
"""
import argparse
import concurrent.futures
import json
import math
import os
import re
import subprocess
import sys
import time

GAMES = {"open": [], "report": ["--config", "configs/report.toml"]}
LEARNERS = ["grawolf", "pg", "sarsa"]
CURVE_TRIALS, CURVE_BLOCK, CURVE_EVAL = 400_000, 20_000, 2_000
CEILING_TRIALS, CEILING_EVAL = 1_600_000, 5_000
T975 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228]


def mean_ci(xs):
    """mean and 95% Student-t half-width"""
    n = len(xs)
    if n == 0:
        return float("nan"), float("nan")
    m = sum(xs) / n
    if n < 2:
        return m, 0.0
    sd = math.sqrt(sum((x - m) ** 2 for x in xs) / (n - 1))
    t = T975[n - 2] if n - 2 < len(T975) else 1.96
    return m, t * sd / math.sqrt(n)


def wilson(k, n, z=1.959963984540054):
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return c - h, c + h


def got(d, key, old):
    """d[key]; results kept by an earlier keepout use the old name"""
    return d[key] if key in d else d[old]


def fmt_ci(m, h):
    return f"{m:.3f} ± {h:.3f}"


class Runner:
    def __init__(self, keepout, out, jobs):
        self.keepout, self.out, self.jobs = keepout, out, jobs
        self.python = None  # the interpreter of the module beside the binary, once a deep job asks

    def module_python(self):
        """the interpreter the Python module beside the binary was built for
        (python/keepout/_version.py, written by CMake), checked once"""
        if self.python is None:
            pythonpath = os.path.join(os.path.dirname(os.path.abspath(self.keepout)), "python")
            version = os.path.join(pythonpath, "keepout", "_version.py")
            if not os.path.exists(version):
                raise SystemExit(f"study: {version} not found: the deep jobs need the Python module built beside "
                                 f"{self.keepout} (KEEPOUT_PYTHON, docs/INSTALL.md)")
            with open(version) as f:
                m = re.search(r'^python = "([^"]*)"', f.read(), re.M)
            python = m.group(1) if m and m.group(1) else sys.executable
            r = subprocess.run([python, "-c", "import numpy, torch, keepout.deep"], capture_output=True, text=True,
                               env=dict(os.environ, PYTHONPATH=pythonpath))
            if r.returncode != 0:
                last = (r.stderr.strip().splitlines() or ["?"])[-1]
                raise SystemExit(f"study: the deep jobs run {python} -m keepout.deep (the interpreter the module "
                                 f"was built for), which cannot import numpy, torch and keepout.deep: {last} "
                                 "(apt-get install python3-numpy python3-torch)")
            self.python = python
        return self.python

    def path(self, study, name):
        return os.path.join(self.out, study, name + ".json")

    def load(self, study, name):
        p = self.path(study, name)
        if not os.path.exists(p):
            return None
        with open(p) as f:
            return json.load(f)

    def run(self, study, jobs):
        """jobs: [(name, argv)]; runs those without a result, jobs at a time"""
        os.makedirs(os.path.join(self.out, study), exist_ok=True)
        todo = [(n, a) for n, a in jobs if not os.path.exists(self.path(study, n))]
        print(f"{study}: {len(jobs)} jobs, {len(todo)} to run", file=sys.stderr, flush=True)
        if any(a[0] == "@deep" for _, a in todo):
            self.module_python()  # checked before the first job, not inside each

        def one(job):
            name, argv = job
            # "@deep ..." is python3 -m keepout.deep ..., on the module built beside the binary
            command = [self.module_python(), "-m", "keepout.deep"] + argv[1:] if argv[0] == "@deep" \
                else [self.keepout] + argv
            env = dict(os.environ, PYTHONPATH=os.path.join(os.path.dirname(os.path.abspath(self.keepout)), "python"))
            start = time.perf_counter()
            r = subprocess.run(command, capture_output=True, text=True, env=env)
            if r.returncode != 0:
                raise RuntimeError(f"{study}/{name}: {' '.join(command)} failed:\n{r.stderr}")
            data = json.loads(r.stdout)
            data["argv"] = argv
            data["wall_s"] = time.perf_counter() - start
            tmp = self.path(study, name) + ".partial"
            with open(tmp, "w") as f:
                json.dump(data, f)
            os.replace(tmp, self.path(study, name))
            return name

        with concurrent.futures.ThreadPoolExecutor(self.jobs) as pool:
            for i, name in enumerate(pool.map(one, todo), 1):
                if i % 10 == 0 or i == len(todo):
                    print(f"  {study}: {i}/{len(todo)} ({name})", file=sys.stderr, flush=True)


def pairing(role, agent, opponent="random"):
    return ["--attacker", agent, "--defender", opponent] if role == "attacker" else \
        ["--attacker", opponent, "--defender", agent]


def role_win(attacker_fraction, role):
    """the win fraction of `role`"""
    return attacker_fraction if role == "attacker" else 1.0 - attacker_fraction


# --- floors: the fixed agents against the random opponent ---------------------

FLOOR_AGENTS = {"attacker": ["random", "heuristic"] + [f"fixed:{k}" for k in range(7)],
                "defender": ["random", "still", "heuristic"] + [f"fixed:{k}" for k in range(7)]}
FLOOR_TRIALS = 20_000


def floors_jobs(seeds):
    for g, gargs in GAMES.items():
        for role, agents in FLOOR_AGENTS.items():
            for a in agents:
                yield (f"{g}_{role}_{a.replace(':', '')}",
                       ["play", "--trials", str(FLOOR_TRIALS), "--seed", "1", "--json"] + gargs + pairing(role, a))


def floors(r, game, role):
    """{agent: (role win, lo, hi)}"""
    out = {}
    for a in FLOOR_AGENTS[role]:
        d = r.load("floors", f"{game}_{role}_{a.replace(':', '')}")
        if d is None:
            continue
        lo, hi = wilson(d["attacker_wins"], d["trials"])
        f = d["attacker_wins"] / d["trials"]
        out[a] = (role_win(f, role), *sorted((role_win(lo, role), role_win(hi, role))))
    return out


# --- learning curves ----------------------------------------------------------

def curve_jobs(seeds):
    for g, gargs in GAMES.items():
        for role in ("attacker", "defender"):
            for l in LEARNERS:
                for s in range(1, seeds + 1):
                    yield (f"{g}_{role}_{l}_s{s}",
                           ["train", "--trials", str(CURVE_TRIALS), "--block", str(CURVE_BLOCK), "--eval",
                            str(CURVE_EVAL), "--seed", str(s), "--json"] + gargs + pairing(role, l))


def ceiling_jobs(seeds):
    for g, gargs in GAMES.items():
        for role in ("attacker", "defender"):
            for l in ("grawolf", "sarsa"):
                for s in (101, 102):
                    yield (f"{g}_{role}_{l}_s{s}",
                           ["train", "--trials", str(CEILING_TRIALS), "--block", str(CEILING_TRIALS // 4), "--eval",
                            str(CEILING_EVAL), "--seed", str(s), "--json"] + gargs + pairing(role, l))


def curve_points(r, study, game, role, learner, seeds):
    """per seed: [(trials, online, sample, greedy)] as the role's win fraction"""
    runs = []
    for s in seeds:
        d = r.load(study, f"{game}_{role}_{learner}_s{s}")
        if d is None:
            continue
        runs.append([(c["trials"], role_win(got(c, "attacker_wins_fraction", "fraction"), role), role_win(c["frozen_sample"], role),
                      role_win(c["frozen_greedy"], role), c["winning_steps"][0 if role == "attacker" else 1])
                     for c in d["curve"]])
    return runs


def ceiling_of(r, game, role, seeds):
    """the best frozen result found for `role` against the random opponent by
    any learner, variant and evaluation policy: the largest last point (mean over
    its seeds) of the long runs, the curves, the WoLF variants and the options"""
    best, how = -1.0, ""
    candidates = [("ceilings", l, l, (101, 102)) for l in ("grawolf", "sarsa")] + \
                 [("curves", l, l, seeds) for l in LEARNERS] + \
                 [("wolf", str(i), label, seeds) for i, (label, _) in enumerate(wolf_variants(r, game, role, seeds))] + \
                 [("options", str(i), "grawolf, " + label, seeds) for i, (label, _) in enumerate(OPTIONS)]
    for study, key, label, ss in candidates:
        runs = curve_points(r, study, game, role, key, ss)
        if not runs:
            continue
        for k, name in ((2, "sample"), (3, "greedy")):
            m, _ = mean_ci([run[-1][k] for run in runs])
            if m > best:
                best, how = m, f"{label}, frozen {name}, {runs[0][-1][0]:,} trials ({len(runs)} seeds)"
    return best, how


def summarize_curves(r, seeds):
    seeds = list(range(1, seeds + 1))
    lines = []
    for game in GAMES:
        lines.append(f"\n### {game} game\n")
        lines.append("Win fraction of the learner's role against the random opponent (mean over seeds ± 95% t "
                     "half-width); share = (x − random) / (ceiling − random); 'to 90%': the first curve point "
                     "whose mean reaches 90% of the achievable gain.\n")
        lines.append("| role | learner | online, last 20k | frozen sample | frozen greedy | share (sample / greedy) "
                     "| to 90% (sample / greedy) | WoLF winning steps |")
        lines.append("|---|---|---|---|---|---|---|---|")
        for role in ("attacker", "defender"):
            fl = floors(r, game, role)
            floor = fl["random"][0]
            ceil, how = ceiling_of(r, game, role, seeds)
            for l in LEARNERS:
                runs = curve_points(r, "curves", game, role, l, seeds)
                if not runs:
                    continue
                last = [run[-1] for run in runs]
                on, sa, gr = (mean_ci([x[k] for x in last]) for k in (1, 2, 3))
                share = lambda x: (x - floor) / (ceil - floor) if ceil > floor else float("nan")

                def reach(k):
                    target = floor + 0.9 * (ceil - floor)
                    for i in range(len(runs[0])):
                        m, _ = mean_ci([run[i][k] for run in runs if i < len(run)])
                        if m >= target:
                            return f"{runs[0][i][0]:,}"
                    return "not in 400k"
                win = [x[4] for run in runs for x in run if x[4] is not None]
                w = f"{sum(win) / len(win):.2f}" if win and l != "sarsa" else "—"
                lines.append(f"| {role} | {l} ({len(runs)} seeds) | {fmt_ci(*on)} | {fmt_ci(*sa)} | {fmt_ci(*gr)} | "
                             f"{share(sa[0]):.2f} / {share(gr[0]):.2f} | {reach(2)} / {reach(3)} | {w} |")
            lines.append(f"| {role} | ceiling: {how} | | | {ceil:.3f} | 1 | | |")
        lines.append(f"\nFloors ({FLOOR_TRIALS:,} trials, seed 1, the role's win fraction with its 95% Wilson interval):\n")
        lines.append("| role | " + " | ".join(FLOOR_AGENTS["defender"]) + " |")
        lines.append("|---|" + "---|" * len(FLOOR_AGENTS["defender"]))
        for role in ("attacker", "defender"):
            fl = floors(r, game, role)
            cells = [f"{fl[a][0]:.3f} [{fl[a][1]:.3f}, {fl[a][2]:.3f}]" if a in fl else "—" for a in FLOOR_AGENTS["defender"]]
            lines.append(f"| {role} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_curves(r, seeds, out_dir):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    seeds = list(range(1, seeds + 1))
    for game in GAMES:
        fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
        for ax, role in zip(axes, ("attacker", "defender")):
            fl = floors(r, game, role)
            ceil, _ = ceiling_of(r, game, role, seeds)
            for l, colour in zip(LEARNERS, ("tab:green", "tab:blue", "tab:orange")):
                runs = curve_points(r, "curves", game, role, l, seeds)
                if not runs:
                    continue
                xs = [p[0] for p in runs[0]]
                for k, style, name in ((2, "-", "sample"), (3, "--", "greedy")):
                    ms = [mean_ci([run[i][k] for run in runs]) for i in range(len(xs))]
                    ax.plot(xs, [m for m, _ in ms], style, color=colour, label=f"{l}, frozen {name}")
                    ax.fill_between(xs, [m - h for m, h in ms], [m + h for m, h in ms], color=colour, alpha=0.15)
            ax.axhline(ceil, color="black", lw=1, label=f"ceiling {ceil:.3f}")
            ax.axhline(fl["random"][0], color="grey", lw=1, ls=":", label=f"random {fl['random'][0]:.3f}")
            best = max((v[0], a) for a, v in fl.items() if a != "random")
            ax.axhline(best[0], color="grey", lw=1, ls="-.", label=f"best fixed agent ({best[1]}) {best[0]:.3f}")
            ax.set_title(f"{game} game: {role} learning against the random {'defender' if role == 'attacker' else 'attacker'}")
            ax.set_xlabel("training trials")
            ax.set_ylabel(f"{role} win fraction (frozen, {CURVE_EVAL} trials a point)")
            ax.legend(fontsize=7)
            ax.grid(alpha=0.3)
        fig.tight_layout()
        path = os.path.join(out_dir, f"curves_{game}.png")
        fig.savefig(path + ".partial.png", dpi=90)
        os.replace(path + ".partial.png", path)
        print(f"wrote {path}", file=sys.stderr)


# --- the hindsight oracle: the best fixed route of each start -----------------

ORACLE_TRIALS, ORACLE_GRID = 2_000, 16


def oracle_jobs(seeds):
    for g, gargs in GAMES.items():
        for role in ("attacker", "defender"):
            for opponent in ("random", "heuristic"):
                yield (f"{g}_{role}_{opponent}", ["oracle", "--role", role, "--opponent", opponent, "--trials",
                                                   str(ORACLE_TRIALS), "--grid", str(ORACLE_GRID), "--seed", "1",
                                                   "--json"] + gargs)


VS_HEURISTIC_TRIALS = 200_000


def vs_heuristic_jobs(seeds):
    """learners against the heuristic opponent, whose oracle ceiling is a true bound on routes"""
    for g, gargs in GAMES.items():
        for role in ("attacker", "defender"):
            for l in ("grawolf", "sarsa"):
                for s in range(1, seeds + 1):
                    yield (f"{g}_{role}_{l}_s{s}",
                           ["train", "--trials", str(VS_HEURISTIC_TRIALS), "--block", "20000", "--eval", "2000",
                            "--seed", str(s), "--json"] + gargs + pairing(role, l, "heuristic"))


def summarize_vs_heuristic(r, seeds):
    lines = ["| game | role | learner | frozen sample | frozen greedy | floor: random play "
             "against it | hindsight oracle | share of the gain to the oracle (sample / greedy) |",
             "|---|---|---|---|---|---|---|---|"]
    for g in GAMES:
        for role in ("attacker", "defender"):
            o = r.load("oracle", f"{g}_{role}_heuristic")
            # floors against the heuristic opponent, from the same floors study where they exist
            for l in ("grawolf", "sarsa"):
                runs = curve_points(r, "vs_heuristic", g, role, l, range(1, seeds + 1))
                if not runs or o is None:
                    continue
                sa = mean_ci([run[-1][2] for run in runs])
                gr = mean_ci([run[-1][3] for run in runs])
                fl = r.load("vs_heuristic_floor", f"{g}_{role}")
                floor = role_win(fl["attacker_wins"] / fl["trials"], role) if fl else float("nan")
                best = got(o, "oracle_wins_fraction", "oracle_win_fraction")
                share = lambda x: (x - floor) / (best - floor)
                lines.append(f"| {g} | {role} | {l} ({len(runs)} seeds, {runs[0][-1][0]:,} trials) | {fmt_ci(*sa)} | "
                             f"{fmt_ci(*gr)} | {floor:.3f} (random) | {best:.3f} | {share(sa[0]):.2f} / "
                             f"{share(gr[0]):.2f} |")
    return "\n".join(lines)


def vs_heuristic_floor_jobs():
    for g, gargs in GAMES.items():
        for role in ("attacker", "defender"):
            yield (f"{g}_{role}", ["play", "--trials", str(FLOOR_TRIALS), "--seed", "1", "--json"] + gargs +
                   pairing(role, "random", "heuristic"))


def summarize_oracle(r):
    lines = [f"| game | role | opponent | direct route | hindsight oracle ({ORACLE_GRID}×{ORACLE_GRID} via points, "
             f"{ORACLE_TRIALS:,} starts) |", "|---|---|---|---|---|"]
    for g in GAMES:
        for role in ("attacker", "defender"):
            for opponent in ("random", "heuristic"):
                d = r.load("oracle", f"{g}_{role}_{opponent}")
                if d is None:
                    continue
                cells = []
                for who in ("direct", "oracle"):
                    f = got(d, f"{who}_wins_fraction", f"{who}_win_fraction")
                    lo, hi = got(d, f"{who}_wins_ci95", f"{who}_ci95")
                    cells.append(f"{f:.3f} [{lo:.3f}, {hi:.3f}]")
                lines.append(f"| {g} | {role} | {opponent} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines)


# --- WoLF: GraWoLF against PG at delta_w, delta_l and the matched mean step ----

WOLF_TRIALS = 100_000


def wolf_variants(r, game, role, seeds):
    """(label, extra argv); the matched step needs GraWoLF's winning fraction"""
    p = f"learner.{role}"
    v = [("grawolf (δ_w 0.2, δ_l 0.4)", ["--" + role, "grawolf"]),
         ("pg, δ = δ_w = 0.2", ["--" + role, "pg"]),
         ("pg, δ = δ_l = 0.4", ["--" + role, "pg", "--set", f"{p}.delta_win=0.4"])]
    win = []
    for s in seeds:
        d = r.load("wolf", f"{game}_{role}_0_s{s}")
        if d:
            win += [c["winning_steps"][0 if role == "attacker" else 1] for c in d["curve"]]
    if win:
        f = sum(win) / len(win)
        delta = round(0.2 * f + 0.4 * (1 - f), 4)
        v.append((f"pg, δ = matched mean {delta}", ["--" + role, "pg", "--set", f"{p}.delta_win={delta}"]))
    return v


def wolf_jobs(r, seeds):
    for g, gargs in GAMES.items():
        for role in ("attacker", "defender"):
            other = "defender" if role == "attacker" else "attacker"
            for i, (_, argv) in enumerate(wolf_variants(r, g, role, range(1, seeds + 1))):
                for s in range(1, seeds + 1):
                    yield (f"{g}_{role}_{i}_s{s}",
                           ["train", "--trials", str(WOLF_TRIALS), "--block", "20000", "--eval", "4000", "--seed",
                            str(s), "--json", f"--{other}", "random"] + gargs + argv)


def summarize_wolf(r, seeds):
    lines = ["| game | role | learner | frozen sample | frozen greedy | winning steps |", "|---|---|---|---|---|---|"]
    for g in GAMES:
        for role in ("attacker", "defender"):
            for i, (label, _) in enumerate(wolf_variants(r, g, role, range(1, seeds + 1))):
                ds = [r.load("wolf", f"{g}_{role}_{i}_s{s}") for s in range(1, seeds + 1)]
                ds = [d for d in ds if d]
                if not ds:
                    continue
                sa = mean_ci([role_win(d["curve"][-1]["frozen_sample"], role) for d in ds])
                gr = mean_ci([role_win(d["curve"][-1]["frozen_greedy"], role) for d in ds])
                ws = [c["winning_steps"][0 if role == "attacker" else 1] for d in ds for c in d["curve"]]
                w = f"{sum(ws) / len(ws):.2f}" if ws and ws[0] is not None else "—"
                lines.append(f"| {g} | {role} | {label} ({len(ds)} seeds) | {fmt_ci(*sa)} | {fmt_ci(*gr)} | {w} |")
    return "\n".join(lines)


# --- self-play and exploitability (the challenger method) ---------------------

SELFPLAY_TRIALS, CHALLENGE_TRIALS, CHALLENGE_EVAL = 100_000, 100_000, 4_000


def selfplay_variants(r, game, seeds):
    v = [("grawolf", "grawolf", [])]
    for i, (label, argv) in enumerate(wolf_variants(r, game, "attacker", seeds)):
        if "matched" in label:
            delta = argv[-1].split("=")[1]
            v.append((f"pg, δ = {delta} (matched)", "pg",
                      ["--set", f"learner.attacker.delta_win={delta}", "--set", f"learner.defender.delta_win={delta}"]))
    v.append(("pg, δ = 0.2", "pg", []))
    return v


def selfplay_jobs(r, seeds, stage):
    """stage 0: self-play, saving both learners; stage 1: challenge each"""
    for g, gargs in GAMES.items():
        for i, (label, learner, sets) in enumerate(selfplay_variants(r, g, range(1, seeds + 1))):
            for s in range(1, seeds + 1):
                d = os.path.join(r.out, "selfplay_ckpt", f"{g}_{i}_s{s}")
                if stage == 0:
                    yield (f"{g}_{i}_s{s}", ["train", "--trials", str(SELFPLAY_TRIALS), "--block", "20000", "--eval",
                                             "4000", "--seed", str(s), "--json", "--attacker", learner, "--defender",
                                             learner, "--save", d] + gargs + sets)
                else:
                    for role in ("attacker", "defender"):
                        yield (f"{g}_{i}_s{s}_{role}",
                               ["challenge", "--policy", f"ckpt:{d}/{role}.ckpt", "--challenger", "grawolf",
                                "--trials", str(CHALLENGE_TRIALS), "--eval", str(CHALLENGE_EVAL), "--seed",
                                str(1000 + s), "--challenger-evaluation", "greedy", "--json"] + gargs)


def summarize_selfplay(r, seeds):
    lines = ["| game | self-play learners | attacker wins, frozen sample | a challenger attacker wins | "
             "a challenger defender wins | winning steps (attacker / defender) |", "|---|---|---|---|---|---|"]
    for g in GAMES:
        for i, (label, _, _) in enumerate(selfplay_variants(r, g, range(1, seeds + 1))):
            sp = [r.load("selfplay", f"{g}_{i}_s{s}") for s in range(1, seeds + 1)]
            sp = [d for d in sp if d]
            if not sp:
                continue
            sa = mean_ci([d["curve"][-1]["frozen_sample"] for d in sp])
            ch = {}
            for role, challenger in (("defender", "attacker"), ("attacker", "defender")):
                xs = [r.load("challenge", f"{g}_{i}_s{s}_{role}") for s in range(1, seeds + 1)]
                ch[challenger] = mean_ci([got(x, "challenger_wins_fraction", "challenger_win_fraction") for x in xs if x])
            wa = [c["winning_steps"][0] for d in sp for c in d["curve"]]
            wd = [c["winning_steps"][1] for d in sp for c in d["curve"]]
            w = f"{sum(wa) / len(wa):.2f} / {sum(wd) / len(wd):.2f}" if wa[0] is not None else "—"
            lines.append(f"| {g} | {label} ({len(sp)} seeds) | {fmt_ci(*sa)} | {fmt_ci(*ch['attacker'])} | "
                         f"{fmt_ci(*ch['defender'])} | {w} |")
    return "\n".join(lines)


# --- matrix games: the report's 2:1 ratio against delta_w = delta_l ------------

MATRIX = [("δ_l = 2 δ_w (the report's ratio): 0.001, 0.002", "grawolf", ["--delta-win", "0.001", "--delta-lose", "0.002"]),
          ("δ_l = 4 δ_w (keepout's matrix default): 0.001, 0.004", "grawolf", []),
          ("δ_w = δ_l = 0.001 (no WoLF)", "grawolf", ["--delta-win", "0.001", "--delta-lose", "0.001"]),
          ("δ_w = δ_l = 0.002", "grawolf", ["--delta-win", "0.002", "--delta-lose", "0.002"]),
          ("pg, δ = 0.001", "pg", [])]


def matrix_jobs(seeds):
    for game in ("matching-pennies", "rps", "shapley"):
        for i, (_, learner, argv) in enumerate(MATRIX):
            for s in range(1, seeds + 1):
                yield (f"{game}_{i}_s{s}", ["matrix", "--game", game, "--row", learner, "--col", learner, "--steps",
                                            "500000", "--seed", str(s), "--json"] + argv)


def summarize_matrix(r, seeds):
    lines = ["| game | GraWoLF self-play | final distance (row) | largest distance, last fifth |", "|---|---|---|---|"]
    for game in ("matching-pennies", "rps", "shapley"):
        for i, (label, _, _) in enumerate(MATRIX):
            ds = [r.load("matrix", f"{game}_{i}_s{s}") for s in range(1, seeds + 1)]
            ds = [d for d in ds if d]
            if not ds:
                continue
            fd = mean_ci([d["row_distance"] for d in ds])
            late = mean_ci([d["late_max_distance"] for d in ds])
            lines.append(f"| {game} | {label} ({len(ds)} seeds) | {fmt_ci(*fd)} | {fmt_ci(*late)} |")
    return "\n".join(lines)


# --- the learner options ------------------------------------------------------

OPTIONS = [("default (report: γ^t in eq. 4, γ = 0.8 per decision, traces by the current τ)", []),
           ("actor_gamma_t = false", ["actor_gamma_t=false"]),
           ("gamma_per_s = 0.904 (γ = 0.99 per 100 ms decision)", ["gamma_per_s=0.904382075008804"]),
           ("trace_tau = previous", ["trace_tau=previous"])]
OPTION_TRIALS = 100_000


def options_jobs(seeds):
    for g, gargs in GAMES.items():
        for role in ("attacker", "defender"):
            for i, (_, sets) in enumerate(OPTIONS):
                argv = sum((["--set", f"learner.{role}.{x}"] for x in sets), [])
                for s in range(1, seeds + 1):
                    yield (f"{g}_{role}_{i}_s{s}",
                           ["train", "--trials", str(OPTION_TRIALS), "--block", "20000", "--eval", "4000", "--seed",
                            str(s), "--json"] + gargs + pairing(role, "grawolf") + argv)


def summarize_options(r, seeds):
    lines = ["| game | role | GraWoLF option | frozen sample, 20k | frozen sample, 100k | frozen greedy, 100k |",
             "|---|---|---|---|---|---|"]
    for g in GAMES:
        for role in ("attacker", "defender"):
            for i, (label, _) in enumerate(OPTIONS):
                ds = [r.load("options", f"{g}_{role}_{i}_s{s}") for s in range(1, seeds + 1)]
                ds = [d for d in ds if d]
                if not ds:
                    continue
                early = mean_ci([role_win(d["curve"][0]["frozen_sample"], role) for d in ds])
                sa = mean_ci([role_win(d["curve"][-1]["frozen_sample"], role) for d in ds])
                gr = mean_ci([role_win(d["curve"][-1]["frozen_greedy"], role) for d in ds])
                lines.append(f"| {g} | {role} | {label} ({len(ds)} seeds) | {fmt_ci(*early)} | {fmt_ci(*sa)} | "
                             f"{fmt_ci(*gr)} |")
    return "\n".join(lines)


# --- deep reinforcement learning beside GraWoLF (keepout.deep) -----------------

DEEP_LEARNERS = ["ppo", "dqn", "grawolf", "pg", "sarsa"]
DEEP_TRIALS, DEEP_BLOCK, DEEP_EVAL = 20_000, 5_000, 2_000
DEEP_SELFPLAY = ["ppo", "dqn", "grawolf", "pg"]  # pg: GraWoLF without WoLF, where WoLF's rule shows


def deep_jobs(r, seeds, roles=("attacker", "defender"), opponents=("random", "heuristic")):
    """every learner, role and opponent at one budget, each evaluated frozen as
    `keepout train --eval` evaluates (the same C++ matches for all of them)"""
    for g, gargs in GAMES.items():
        for role in roles:
            for opp in opponents:
                for l in DEEP_LEARNERS:
                    for s in range(1, seeds + 1):
                        name = f"{g}_{role}_{opp}_{l}_s{s}"
                        common = ["--trials", str(DEEP_TRIALS), "--block", str(DEEP_BLOCK), "--eval", str(DEEP_EVAL),
                                  "--seed", str(s), "--json"] + gargs + pairing(role, l, opp)
                        if l in ("ppo", "dqn"):
                            yield name, ["@deep", "train", "--save", os.path.join(r.out, "deep", "ckpt", name)] + common
                        else:
                            yield name, ["train"] + common


def deep_selfplay_jobs(r, seeds, stage):
    """stage 0: both roles learn at once (self-play), saved; stage 1: a fresh
    GraWoLF challenger trained against each frozen policy (exploitability)"""
    for g, gargs in GAMES.items():
        for l in DEEP_SELFPLAY:
            for s in range(1, seeds + 1):
                name = f"{g}_{l}_s{s}"
                save = os.path.join(r.out, "deep-selfplay", "ckpt", name)
                if stage == 0:
                    common = ["--trials", str(DEEP_TRIALS), "--block", str(DEEP_BLOCK), "--seed", str(s), "--json",
                              "--save", save] + gargs + ["--attacker", l, "--defender", l]
                    yield name, (["@deep", "train"] if l in ("ppo", "dqn") else ["train"]) + common
                else:
                    for role in ("attacker", "defender"):
                        yield f"{name}_{role}", ["challenge", "--policy", f"ckpt:{save}/{role}.ckpt", "--trials",
                                                 str(DEEP_TRIALS), "--eval", str(DEEP_EVAL), "--seed", str(100 + s),
                                                 "--json"] + gargs


def deep_final_jobs(r, seeds, stage):
    """every learner's policy after DEEP_TRIALS against the random opponent, played by `keepout play` on the same
    trials: seed 1000 + s for every learner of seed s. Stage 0 trains the tile-coded learners again with --save (the
    curves' runs interleave their evaluations with training, so they kept no checkpoint); stage 1 plays them all."""
    for g, gargs in GAMES.items():
        for role in ("attacker", "defender"):
            for l in DEEP_LEARNERS:
                for s in range(1, seeds + 1):
                    name = f"{g}_{role}_random_{l}_s{s}"
                    deep_ckpt = os.path.join(r.out, "deep", "ckpt", name)
                    ckpt = deep_ckpt if l in ("ppo", "dqn") else os.path.join(r.out, "deep-final", "ckpt", name)
                    if stage == 0 and l not in ("ppo", "dqn"):
                        yield name, ["train", "--trials", str(DEEP_TRIALS), "--block", str(DEEP_TRIALS), "--seed",
                                     str(s), "--json", "--save", ckpt] + gargs + pairing(role, l)
                    elif stage == 1:
                        for policy in ("sample", "greedy"):
                            yield f"{name}_{policy}", ["play", "--trials", str(DEEP_EVAL), "--seed", str(1000 + s),
                                                       "--set", f"evaluation.policy={policy}", "--json"] + gargs + \
                                pairing(role, f"ckpt:{ckpt}/{role}.ckpt")


# the ceilings of docs/RESULTS.md's "Learning to the ceiling" (the curves and ceilings studies, up to 1.6 M
# trials): used where those studies' results are not in --out
EARLIER_CEILINGS = {("open", "attacker"): 0.982, ("open", "defender"): 0.539,
                    ("report", "attacker"): 0.950, ("report", "defender"): 0.974}


def summarize_deep_final(r, seeds):
    lines = [f"\nEvery learner's policy after {DEEP_TRIALS:,} trials against the random opponent, frozen, on the same "
             f"{DEEP_EVAL:,} trials (`keepout play --seed 1000+s`, seeds s = 1..{seeds}); the role's win fraction, "
             "mean ± 95% t half-width; share of the achievable gain (x − random) / (ceiling − random), the ceiling "
             "the best of the earlier ceiling (docs/RESULTS.md above) and every mean here.\n"]
    for game in GAMES:
        for role in ("attacker", "defender"):
            fl = floors(r, game, role).get("random")
            rows = []
            for l in DEEP_LEARNERS:
                got_ = {}
                for policy in ("sample", "greedy"):
                    xs = []
                    for s in range(1, seeds + 1):
                        d = r.load("deep-final", f"{game}_{role}_random_{l}_s{s}_{policy}")
                        if d is not None:
                            xs.append(role_win(d["attacker_wins"] / d["trials"], role))
                    if xs:
                        got_[policy] = (mean_ci(xs), len(xs))
                if got_:
                    rows.append((l, got_))
            if not rows or not fl:
                continue
            earlier, _ = ceiling_of(r, game, role, list(range(1, seeds + 1)))
            if earlier < 0:
                earlier = EARLIER_CEILINGS[(game, role)]
            ceiling = max([earlier] + [m for _, g in rows for (m, _), _ in g.values()])
            lines.append(f"\n#### {game} game, {role}: random {fl[0]:.3f}, earlier ceiling {earlier:.3f}, "
                         f"ceiling now {ceiling:.3f}\n")
            lines.append("| learner | seeds | frozen sample | frozen greedy | share (sample / greedy) |")
            lines.append("|---|---|---|---|---|")
            for l, got_ in rows:
                cells = [fmt_ci(*got_[p][0]) if p in got_ else "—" for p in ("sample", "greedy")]
                shares = " / ".join(f"{(got_[p][0][0] - fl[0]) / (ceiling - fl[0]):.2f}" if p in got_ else "—"
                                    for p in ("sample", "greedy"))
                lines.append(f"| {l} | {max(n for _, n in got_.values())} | {cells[0]} | {cells[1]} | {shares} |")
    return "\n".join(lines)


def deep_points(r, game, role, opp, learner, seeds):
    """per seed: [(trials, seconds, sample, greedy)], the role's win fractions"""
    runs = []
    for s in seeds:
        d = r.load("deep", f"{game}_{role}_{opp}_{learner}_s{s}")
        if d is None:
            continue
        if learner in ("ppo", "dqn"):
            runs.append([(c["trials"], c["seconds"], role_win(c["sample_attacker_wins"], role),
                          role_win(c["greedy_attacker_wins"], role)) for c in d["curve"]])
        else:  # the binary's curve; its seconds shared out by trials (it runs at one speed)
            total = d["curve"][-1]["trials"]
            runs.append([(c["trials"], d["wall_s"] * c["trials"] / total, role_win(c["frozen_sample"], role),
                          role_win(c["frozen_greedy"], role)) for c in d["curve"]])
    return runs


def summarize_deep(r, seeds):
    seeds = list(range(1, seeds + 1))
    lines = []
    for game in GAMES:
        for role in ("attacker", "defender"):
            for opp in ("random", "heuristic"):
                rows = []
                for l in DEEP_LEARNERS:
                    runs = deep_points(r, game, role, opp, l, seeds)
                    if not runs:
                        continue
                    cells = []
                    for k in range(len(runs[0])):
                        ms, hs = mean_ci([run[k][2] for run in runs])
                        mg, hg = mean_ci([run[k][3] for run in runs])
                        cells.append(f"{fmt_ci(ms, hs)} / {fmt_ci(mg, hg)}")
                    secs, _ = mean_ci([run[-1][1] for run in runs])
                    rows.append(f"| {l} | {len(runs)} | " + " | ".join(cells) + f" | {secs:.0f} |")
                if not rows:
                    continue
                first = next(runs for runs in (deep_points(r, game, role, opp, l, seeds) for l in DEEP_LEARNERS) if runs)
                points = [p[0] for p in first[0]]
                fl = floors(r, game, role).get("random") if opp == "random" else None
                lines.append(f"\n### {game} game, {role} against the {opp} {'defender' if role == 'attacker' else 'attacker'}\n")
                if fl:
                    lines.append(f"Floor (random {role}): {fl[0]:.3f}. ")
                lines.append(f"{role.capitalize()}'s frozen win fraction, sampled / greedy ({DEEP_EVAL:,} trials a point), "
                             "mean over seeds ± 95% t half-width; seconds: training time on this machine.\n")
                lines.append("| learner | seeds | " + " | ".join(f"{t:,} trials" for t in points) + " | s |")
                lines.append("|---|---|" + "---|" * len(points) + "---|")
                lines += rows
    return "\n".join(lines)


def summarize_deep_selfplay(r, seeds):
    """self-play at DEEP_TRIALS, then each frozen policy against a fresh GraWoLF challenger: how much of its role's
    games a best response takes from it (exploitability; lower is better)"""
    lines = []
    for game in GAMES:
        lines.append(f"\n### {game} game: self-play, {DEEP_TRIALS:,} trials, then a GraWoLF challenger "
                     f"{DEEP_TRIALS:,} trials against each frozen policy\n")
        lines.append("| learner (both roles) | seeds | self-play attacker wins, last block | challenger's win fraction "
                     "against the frozen attacker | against the frozen defender |")
        lines.append("|---|---|---|---|---|")
        for l in DEEP_SELFPLAY:
            online, ca, cd = [], [], []
            for s in range(1, seeds + 1):
                d = r.load("deep-selfplay", f"{game}_{l}_s{s}")
                a = r.load("deep-challenge", f"{game}_{l}_s{s}_attacker")
                b = r.load("deep-challenge", f"{game}_{l}_s{s}_defender")
                if d is None or a is None or b is None:
                    continue
                last = d["curve"][-1]
                online.append(last["train_attacker_wins"] if "train_attacker_wins" in last else last["attacker_wins_fraction"])
                ca.append(a["challenger_wins_fraction"])
                cd.append(b["challenger_wins_fraction"])
            if online:
                lines.append(f"| {l} | {len(online)} | {fmt_ci(*mean_ci(online))} | {fmt_ci(*mean_ci(ca))} | "
                             f"{fmt_ci(*mean_ci(cd))} |")
    return "\n".join(lines)


def plot_deep(r, seeds, out_dir):
    """frozen win fraction against training trials and against training seconds, each learner, each game and role
    (against the random opponent)"""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    seeds = list(range(1, seeds + 1))
    colours = dict(zip(DEEP_LEARNERS, ("tab:red", "tab:purple", "tab:green", "tab:blue", "tab:orange")))
    for game in GAMES:
        fig, axes = plt.subplots(2, 2, figsize=(12, 8.5))
        for col, role in enumerate(("attacker", "defender")):
            fl = floors(r, game, role).get("random")
            for row, (xk, xlabel) in enumerate(((0, "training trials"), (1, "training seconds (one core)"))):
                ax = axes[row][col]
                for l in DEEP_LEARNERS:
                    runs = deep_points(r, game, role, "random", l, seeds)
                    if not runs:
                        continue
                    n = len(runs[0])
                    xs = [sum(run[i][xk] for run in runs) / len(runs) for i in range(n)]
                    for k, style, name in ((2, "-", "sample"), (3, "--", "greedy")):
                        ms = [mean_ci([run[i][k] for run in runs]) for i in range(n)]
                        ax.plot(xs, [m for m, _ in ms], style, marker="o", ms=3, color=colours[l], label=f"{l}, {name}")
                        ax.fill_between(xs, [m - h for m, h in ms], [m + h for m, h in ms], color=colours[l], alpha=0.12)
                if fl:
                    ax.axhline(fl[0], color="grey", lw=1, ls=":", label=f"random {fl[0]:.3f}")
                if row == 1:
                    ax.set_xscale("log")
                ax.set_title(f"{game} game: {role} against the random {'defender' if role == 'attacker' else 'attacker'}")
                ax.set_xlabel(xlabel)
                ax.set_ylabel(f"{role} win fraction (frozen, {DEEP_EVAL:,} trials)")
                ax.grid(alpha=0.3)
                ax.legend(fontsize=6, ncol=2)
        fig.tight_layout()
        path = os.path.join(out_dir, f"deep_{game}.png")
        fig.savefig(path + ".partial.png", dpi=90)
        os.replace(path + ".partial.png", path)
        print(f"wrote {path}", file=sys.stderr)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("studies", nargs="+")
    ap.add_argument("--keepout", default="build/release/keepout")
    ap.add_argument("--out", default="results/study")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--seeds", type=int, default=5)
    a = ap.parse_args()
    r = Runner(a.keepout, a.out, a.jobs)
    todo = a.studies if "all" not in a.studies else \
        ["floors", "curves", "ceilings", "oracle", "heuristic", "wolf", "selfplay", "matrix", "options", "summary", "plots"]
    for study in todo:
        if study == "floors":
            r.run("floors", list(floors_jobs(a.seeds)))
        elif study == "curves":
            r.run("curves", list(curve_jobs(a.seeds)))
        elif study == "ceilings":
            r.run("ceilings", list(ceiling_jobs(a.seeds)))
        elif study == "wolf":
            r.run("wolf", [j for j in wolf_jobs(r, a.seeds) if "_0_" in j[0]])  # GraWoLF first: the matched step
            r.run("wolf", list(wolf_jobs(r, a.seeds)))
        elif study == "selfplay":
            r.run("selfplay", list(selfplay_jobs(r, a.seeds, 0)))
            r.run("challenge", list(selfplay_jobs(r, a.seeds, 1)))
        elif study == "matrix":
            r.run("matrix", list(matrix_jobs(a.seeds)))
        elif study == "oracle":
            r.run("oracle", list(oracle_jobs(a.seeds)))
        elif study == "heuristic":
            r.run("vs_heuristic_floor", list(vs_heuristic_floor_jobs()))
            r.run("vs_heuristic", list(vs_heuristic_jobs(a.seeds)))
        elif study == "options":
            r.run("options", list(options_jobs(a.seeds)))
        elif study == "summary":
            text = ["## Learning curves, floors and ceilings", summarize_curves(r, a.seeds),
                    "\n## WoLF in Keepout", summarize_wolf(r, a.seeds),
                    "\n## Self-play and exploitability", summarize_selfplay(r, a.seeds),
                    "\n## WoLF in the matrix games", summarize_matrix(r, a.seeds),
                    "\n## Learner options", summarize_options(r, a.seeds),
                    "\n## The hindsight oracle", summarize_oracle(r),
                    "\n## Against the heuristic opponent, to the oracle", summarize_vs_heuristic(r, a.seeds)]
            out = "\n".join(text) + "\n"
            with open(os.path.join(a.out, "summary.md.partial"), "w") as f:
                f.write(out)
            os.replace(os.path.join(a.out, "summary.md.partial"), os.path.join(a.out, "summary.md"))
            print(out)
        elif study == "deep":
            r.run("deep", list(deep_jobs(r, a.seeds)))
        elif study == "deep-attacker":  # the target first: attackers against the random defender
            r.run("deep", list(deep_jobs(r, a.seeds, roles=("attacker",), opponents=("random",))))
        elif study == "deep-random":  # both roles against random play
            r.run("deep", list(deep_jobs(r, a.seeds, opponents=("random",))))
        elif study == "deep-selfplay":
            r.run("deep-selfplay", list(deep_selfplay_jobs(r, a.seeds, 0)))
            r.run("deep-challenge", list(deep_selfplay_jobs(r, a.seeds, 1)))
        elif study == "deep-final":
            r.run("deep-final", list(deep_final_jobs(r, a.seeds, 0)))
            r.run("deep-final", list(deep_final_jobs(r, a.seeds, 1)))
        elif study == "deep-summary":
            print(summarize_deep(r, a.seeds))
            print(summarize_deep_final(r, a.seeds))
            print(summarize_deep_selfplay(r, a.seeds))
        elif study == "deep-plots":
            plot_deep(r, a.seeds, "docs/img")
        elif study == "plots":
            plot_curves(r, a.seeds, "docs/img")
        else:
            sys.exit(f"study.py: unknown study '{study}'; known: floors curves ceilings oracle heuristic wolf "
                     "selfplay matrix options deep deep-attacker deep-random deep-final deep-selfplay deep-summary deep-plots summary plots all")


if __name__ == "__main__":
    main()
