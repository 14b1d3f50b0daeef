"""python3 -m keepout.deep train: PPO or DQN trained on keepout's game,
saved as keepout checkpoints (docs/PYTHON.md, "Deep RL").

Exit status: 0 done; 2 a usage or config error; 1 any other error (a file
that cannot be read or written). Every error message starts with
'keepout.deep:'."""

import argparse
import json
import sys

from .. import _keepout
from . import ALGORITHMS
from ._common import train
from .dqn import DEFAULTS as DQN_DEFAULTS
from .ppo import DEFAULTS as PPO_DEFAULTS

SETTINGS = {"ppo": PPO_DEFAULTS, "dqn": DQN_DEFAULTS}


def _parse_value(default, text, option):
    if isinstance(default, bool):
        if text.lower() in ("true", "1", "yes"):
            return True
        if text.lower() in ("false", "0", "no"):
            return False
        raise argparse.ArgumentTypeError(f"{option}: {text!r}; expected true or false")
    if isinstance(default, tuple):
        try:
            widths = tuple(int(v) for v in text.split(",") if v.strip())
        except ValueError:
            widths = ()
        if not widths or any(w < 1 or w > 4096 for w in widths):
            raise argparse.ArgumentTypeError(f"{option}: {text!r}; expected layer widths, e.g. 64,64 (1 to 4096 each)")
        return widths
    try:
        v = type(default)(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{option}: {text!r}; expected {'an integer' if isinstance(default, int) else 'a number'}") from None
    if not (v >= 0) or v != v or v == float("inf"):
        raise argparse.ArgumentTypeError(f"{option}: {text!r}; expected a finite number >= 0")
    return v


def _setting_type(default, option):
    return lambda text: _parse_value(default, text, option)


def parser():
    """the top parser, and the train command's"""
    p = argparse.ArgumentParser(prog="python3 -m keepout.deep", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True, metavar="train")
    t = sub.add_parser("train", help="train PPO or DQN, save checkpoints and the learning curve",
                       usage="python3 -m keepout.deep train [--algo ppo|dqn] [--attacker A] [--defender D] [options]",
                       description="Trains the side(s) named by an algorithm (ppo, dqn) against the other, a keepout "
                                   "agent played frozen (random, still, fixed:K, heuristic, ckpt:PATH), or both sides "
                                   "at once (self-play, independent learners). Writes DIR/attacker.ckpt and/or "
                                   "DIR/defender.ckpt (keepout checkpoints: keepout play --attacker ckpt:PATH), "
                                   "DIR/curve.csv and DIR/summary.json.")
    t.add_argument("--algo", choices=sorted(ALGORITHMS), default="ppo",
                   help="the algorithm of a side left unnamed (the attacker by default); default ppo")
    t.add_argument("--config", help="TOML config file of the game (keepout config --dump)")
    t.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override one config key (repeatable)")
    t.add_argument("--attacker", help="ppo, dqn (learns) or a keepout agent (plays frozen); default: --algo")
    t.add_argument("--defender", default="random", help="ppo, dqn (learns) or a keepout agent (plays frozen); default random")
    t.add_argument("--trials", type=int, default=20000, help="training trials; default 20000")
    t.add_argument("--seed", type=int, default=1, help="seed of every generator in the run; default 1")
    t.add_argument("--save", metavar="DIR", help="write the checkpoints, curve.csv and summary.json here")
    t.add_argument("--num-envs", type=int, default=16, help="games played at once; default 16")
    t.add_argument("--block", type=int, default=1000, help="trials per point of the learning curve; default 1000")
    t.add_argument("--eval", type=int, default=0, metavar="N",
                   help="at every point of the curve, also play N trials frozen, sampled and greedy, as keepout "
                        "train --eval does (needs --save); default 0")
    t.add_argument("--tensorboard", metavar="DIR",
                   help="also log the curve's scalars with PyTorch's SummaryWriter into DIR (needs tensorboard)")
    t.add_argument("--threads", type=int, default=1, help="PyTorch's threads; default 1 (the same result on every run)")
    t.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    for algo, defaults in SETTINGS.items():
        g = t.add_argument_group(f"{algo.upper()} settings (CleanRL's names; python3 -m keepout.deep's defaults)")
        for name, default in defaults.items():
            option = f"--{algo}-{name.replace('_', '-')}"
            shown = ",".join(map(str, default)) if isinstance(default, tuple) else default
            g.add_argument(option, dest=f"{algo}__{name}", type=_setting_type(default, option), default=None,
                           metavar="V", help=f"default {shown}")
    return p, t


def main(argv=None):
    top, p = parser()
    a = top.parse_args(argv)
    attacker = a.attacker if a.attacker is not None else a.algo
    for option, v, lo in (("--trials", a.trials, 1), ("--num-envs", a.num_envs, 1), ("--block", a.block, 1),
                          ("--eval", a.eval, 0), ("--threads", a.threads, 1), ("--seed", a.seed, 0)):
        if v < lo:
            p.error(f"{option}: {v}; expected at least {lo}")
    if a.num_envs > 4096:
        p.error(f"--num-envs: {a.num_envs}; expected at most 4096")
    if a.eval and not a.save:
        p.error("--eval plays saved checkpoints: give --save DIR")
    settings = {}
    for algo, defaults in SETTINGS.items():
        chosen = {n: getattr(a, f"{algo}__{n}") for n in defaults if getattr(a, f"{algo}__{n}") is not None}
        if chosen and algo not in (attacker, a.defender):
            p.error(f"--{algo}-* settings given, but no side learns with {algo}")
        settings[algo] = chosen
    overrides = dict(s.split("=", 1) if "=" in s else (s, None) for s in a.set)
    bad = [k for k, v in overrides.items() if v is None]
    if bad:
        p.error(f"--set {bad[0]!r}: expected KEY=VALUE")

    def progress(point, total):
        extra = "".join(f", {k} {point[f'{k}_attacker_wins']:.3f}" for k in ("sample", "greedy")
                        if f"{k}_attacker_wins" in point)
        print(f"keepout.deep train: {point['trials']}/{total} trials, attacker wins {point['train_attacker_wins']:.3f} "
              f"in training{extra}, {point['agent_steps'] / max(point['seconds'], 1e-9):,.0f} agent-steps/s",
              file=sys.stderr, flush=True)

    try:
        cfg = _keepout.load_config(a.config, [f"{k}={v}" for k, v in overrides.items()])
        summary = train(ALGORITHMS, cfg, attacker=attacker, defender=a.defender, trials=a.trials, seed=a.seed,
                        num_envs=a.num_envs, block=a.block, eval_trials=a.eval, save=a.save, progress=progress,
                        threads=a.threads, settings=settings, tensorboard=a.tensorboard)
    except (ValueError, TypeError) as e:  # keepout.ConfigError is a ValueError
        print(f"keepout.deep: {e}", file=sys.stderr)
        return 2
    except (OSError, RuntimeError) as e:
        print(f"keepout.deep: {e}", file=sys.stderr)
        return 1
    if a.json:
        print(json.dumps(summary))
    else:
        last = summary["curve"][-1]
        print(f"{summary['trials']} trials, {summary['agent_steps']} agent-steps in {summary['seconds']:.1f} s "
              f"({summary['agent_steps_per_s']:,.0f}/s, {100 * summary['env_share']:.1f}% in keepout); last block: "
              f"attacker wins {last['train_attacker_wins']:.3f} in training")
        if a.save:
            print(f"saved to {a.save}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
