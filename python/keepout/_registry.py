"""keepout's ids for gymnasium.make: keepout/Attacker-v0 and
keepout/Defender-v0 (the default game), and keepout/Attacker-NAME-v0,
keepout/Defender-NAME-v0 for each game config shipped in the package
(configs/NAME.toml: nxt, report, ssl), registered when `import keepout` finds
gymnasium; max_episode_steps is the game's longest trial in decisions."""

import math
import os

from ._config import load_config

ENTRY_POINT = "keepout._gym:KeepoutGymEnv"
CONFIGS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "configs")


def max_decisions(config):
    """the most decisions a trial of this game can take: its time limit in decision periods"""
    return int(math.ceil(round(config.time_limit_s / config.decision_period_s, 9)))


def env_specs():
    """[{"id", "entry_point", "kwargs", "max_episode_steps"}] as gymnasium.register takes them"""
    games = [(None, None)]
    if os.path.isdir(CONFIGS):
        games += [(os.path.splitext(f)[0], os.path.join(CONFIGS, f)) for f in sorted(os.listdir(CONFIGS))
                  if f.endswith(".toml")]
    out = []
    for name, path in games:
        steps = max_decisions(load_config(path))
        for role in ("attacker", "defender"):
            kwargs = {"role": role} if path is None else {"role": role, "config": path}
            out.append({"id": f"keepout/{role.capitalize()}{'' if name is None else '-' + name}-v0",
                        "entry_point": ENTRY_POINT, "kwargs": kwargs, "max_episode_steps": steps})
    return out


def register(register_fn=None, registry=None):
    """registers env_specs() with register_fn (gymnasium.register), leaving
    ids already in registry alone; returns the ids registered"""
    if register_fn is None:
        import gymnasium

        register_fn, registry = gymnasium.register, gymnasium.envs.registry
    done = []
    for spec in env_specs():
        if registry is not None and spec["id"] in registry:
            continue
        register_fn(**spec)
        done.append(spec["id"])
    return done
