"""Your own learner in keepout's experiments (docs/PYTHON.md, "Your own
learner in keepout's experiments").

    import keepout.experiment
    keepout.experiment.run("configs/table1.toml", agents={"mine": make_mine}, quick=True,
                           sets=['experiment.pairings=["mine:random", "grawolf:random"]'])

runs an experiment config whose pairings name your learners beside keepout's
own, as `keepout experiment` runs it: the same plan (cells, seeds), protocols
(online; train-eval with its frozen evaluation sampled and greedy), results
database (resume, `keepout export`, `keepout plot`) and table. From the shell:

    keepout experiment configs/table1.toml --agent mine=mymodule:make_mine --quick

A factory is called once a robot a run, on the thread that plays it, as
factory(info), info a dict: name, role ("attacker" or "defender"), member (its
index in its team), team (the team's size), seed (the robot's seed, derived
from the run's seed as keepout's own agents' are: use it to seed everything
random), actions (K), trials (the trials it will learn in: the run's online
trials, or its training trials; for annealing), observation_names,
observation_low, observation_high, observation_scale (of its feature
observation, which divided by the scale is in [-1, 1]) and config (the cell's
keepout.Config). It returns a learner with

    start(obs) -> action    the first decision of a trial
    step(reward, obs) -> action    each later one (reward since the last)
    end(reward, obs)        the trial is over (obs: the terminal state)
    policy(obs) -> probabilities   (K of them) for frozen play

obs is the robot's feature observation (float64, as gym_env gives it with
normalize=False); an action is an index in [0, K), or -1 to keep the
navigation point it has. Frozen (train-eval's evaluation), keepout calls only
policy(obs) and draws the action itself, sampled or greedy (uniform among the
most probable) by learn.evaluation, with a generator of its own: a frozen
learner cannot learn. A learner without policy() can run online only.

"ppo" and "dqn" need no factory: they are keepout.deep's learners
(keepout.deep.ppo_agent, dqn_agent) unless agents names them otherwise."""

import argparse
import importlib
import importlib.util
import os
import sys

from . import _keepout
from ._config import check_integer

__all__ = ["run", "load_factory", "main"]


def _sets(sets):
    if sets is None:
        return []
    if isinstance(sets, dict):
        from ._config import override_strings

        return override_strings(sets)
    if isinstance(sets, str):
        return [sets]
    out = list(sets)
    for s in out:
        if not isinstance(s, str) or "=" not in s:
            raise TypeError(f"sets: {s!r}; expected \"KEY=VALUE\" strings (as --set takes) or a dict")
    return out


def _deep(algorithm):
    """keepout.deep's learner, imported when a run first needs it (PyTorch)"""

    def factory(info):
        from .deep import agent

        return agent(algorithm)(info)
    factory.__name__ = f"{algorithm}_agent"
    return factory


# the names a pairing can use without agents=: keepout.deep's learners at their defaults
DEFAULT_AGENTS = {"ppo": _deep("ppo"), "dqn": _deep("dqn")}


def run(config, agents=None, *, configs=(), sets=None, quick=False, db=None, resume=False, threads=1, json=False,
        shard=None):
    """Runs the experiment file `config` with `agents` ({name: factory})
    beside keepout's own, printing what `keepout experiment` prints, and
    returns its results: {"experiment", "db", "seeds", "trials",
    "train_trials", "eval_trials", "cells": [{"attacker", "defender",
    "protocol", "grid", "runs", "planned_runs", "trials",
    "attacker_win_mean", "attacker_win_ci95", "pooled_ci95", and for a
    train-eval cell with learners "evaluation", "other_evaluation",
    "other_attacker_win_mean", "other_attacker_win_ci95"}]}. configs: game
    configs over the file (--config); sets: "KEY=VALUE" overrides (--set) or
    a dict; db: the database (default results/<name>[...].db); resume: go on
    from the runs it holds; threads: worker threads (1 by default: a Python
    learner holds the GIL; the results do not depend on the number).
    "ppo" and "dqn" name keepout.deep's learners at their defaults unless
    agents gives those names."""
    agents = {**DEFAULT_AGENTS, **dict(agents or {})}
    for name, factory in agents.items():
        if not isinstance(name, str):
            raise TypeError(f"agents: the name {name!r} is not a string")
        _keepout.check_external_name(name)
        if not callable(factory):
            raise TypeError(f"agents[{name!r}]: {factory!r} is not callable; expected a factory f(info) -> learner")
    threads = check_integer(threads, "threads", 0, 4 * (os.cpu_count() or 1))
    sys.stdout.flush()
    sys.stderr.flush()
    return _keepout.run_experiment_job(os.fspath(config), [os.fspath(c) for c in configs], _sets(sets), bool(quick),
                                       bool(json), bool(resume), "" if db is None else os.fspath(db),
                                       "" if shard is None else str(shard), threads, agents)


def load_factory(spec):
    """"module:factory" (a module on sys.path, or a path to a .py file) as the callable it names"""
    module, sep, attr = spec.rpartition(":")
    if not sep or not module or not attr:
        raise ValueError(f"{spec!r}: expected MODULE:FACTORY, e.g. mylearner:make (a module, or a file.py)")
    if module.endswith(".py"):
        path = os.path.abspath(module)
        if not os.path.isfile(path):
            raise ValueError(f"{spec!r}: {module} is not a file")
        name = "_keepout_agent_" + os.path.splitext(os.path.basename(path))[0]
        loader = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(loader)
        sys.modules[name] = mod
        loader.loader.exec_module(mod)
    else:
        if "" not in sys.path and os.getcwd() not in sys.path:
            sys.path.insert(0, os.getcwd())
        mod = importlib.import_module(module)
    obj = mod
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"{spec!r}: {module} has no {attr}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise ValueError(f"{spec!r}: {attr} is not callable; expected a factory f(info) -> learner")
    return obj


def _parser():
    p = argparse.ArgumentParser(prog="keepout experiment",
                                description="an experiment of keepout's with your own Python learners in its pairings "
                                            "(docs/PYTHON.md)")
    p.add_argument("file", help="the experiment's TOML file, e.g. configs/table1.toml")
    p.add_argument("--agent", action="append", default=[], metavar="NAME=MODULE:FACTORY", required=True,
                   help="a learner of yours the pairings can name (repeatable)")
    p.add_argument("--config", action="append", default=[], help="a game config applied over the file (repeatable)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override one key (repeatable)")
    p.add_argument("--quick", action="store_true", help="the same experiment at demo scale (the file's quick_* keys)")
    p.add_argument("--json", action="store_true", help="print the results as one JSON object")
    p.add_argument("--resume", action="store_true", help="go on with the experiment already in the database")
    p.add_argument("--db", help="results database (default results/<name>[.quick].db)")
    p.add_argument("--threads", type=int, default=1, help="worker threads (default 1: Python holds the GIL)")
    p.add_argument("--shard", metavar="i/N", help="run only shard i of N, into its own database")
    return p


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    for flag in ("--slurm", "--status"):
        if any(a == flag or a.startswith(flag + "=") for a in argv):
            print(f"keepout experiment: {flag} with --agent: not available for Python learners (run the shards "
                  "with --shard i/N and keepout merge)", file=sys.stderr)
            return 2
    args = _parser().parse_args(argv)
    try:
        agents = {}
        for a in args.agent:
            name, sep, spec = a.partition("=")
            if not sep:
                raise ValueError(f"--agent {a!r}: expected NAME=MODULE:FACTORY")
            if name in agents:
                raise ValueError(f"--agent {a!r}: {name} is given twice")
            agents[name] = load_factory(spec)
        run(args.file, agents, configs=args.config, sets=args.set, quick=args.quick, db=args.db, resume=args.resume,
            threads=args.threads, json=args.json, shard=args.shard)
    except KeyboardInterrupt:
        print("keepout experiment: interrupted; the runs finished are kept (--resume goes on)", file=sys.stderr)
        return 130
    except (ValueError, TypeError, ImportError) as e:
        print(f"keepout experiment: {e}", file=sys.stderr)
        return 2
    except (RuntimeError, OSError) as e:
        print(f"keepout experiment: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
