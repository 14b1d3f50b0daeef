"""keepout: the adversarial robot game Keepout as a PettingZoo-style
environment, and GraWoLF, PG and SARSA(lambda) as learners for any
environment (docs/PYTHON.md).

    import keepout
    env = keepout.parallel_env(render_mode="rgb_array")
    observations, infos = env.reset(seed=1)
    while env.agents:
        actions = {a: env.action_space(a).sample() for a in env.agents}
        observations, rewards, terminations, truncations, infos = env.step(actions)
"""

from ._version import __version__, python as _built_for, python_version as _built_for_version  # noqa: F401


def _explain(error):
    # the module is compiled for one interpreter (docs/INSTALL.md): say which, not only what is missing
    import sys

    here = f"{sys.version_info.major}.{sys.version_info.minor}"
    if ".so" in str(error):  # a shared library of the core's, not the interpreter
        return ImportError(
            f"keepout {__version__}: {error}. The compiled module links the core's shared libraries of the "
            "release it was built on (fmt, toml++, SQLite, libpng, FreeType); on Debian 12: apt-get install "
            "libfmt9 libtomlplusplus3 libsqlite3-0 libpng16-16 libfreetype6 (docs/INSTALL.md)")
    return ImportError(
        f"keepout {__version__}: {error}. Its compiled module was built for Python {_built_for_version} "
        f"({_built_for}); this is Python {here} ({sys.executable}). Run it with {_built_for}, or install "
        "numpy into this interpreter, or build keepout for it (docs/INSTALL.md)")


try:
    import numpy  # noqa: F401
    from . import _keepout
except ImportError as e:
    raise _explain(e) from e
from ._keepout import (  # noqa: F401
    Config,
    ConfigError,
    IndexHashTable,
    MatrixLearner,
    config_keys,
    derive_seed,
    matrix_game_names,
    matrix_learner_names,
    matrix_payoffs,
    tiles,
    tiles_hashed,
    tiles_wrap,
)
from ._config import load_config  # noqa: F401
from ._env import KeepoutParallelEnv, KeepoutVectorEnv, Observations, parallel_env, vector_env  # noqa: F401
from ._gym import KeepoutGymEnv, KeepoutGymVectorEnv, gym_env, gym_vector_env  # noqa: F401
from ._learn import Agent, Learner, TileCoder, TiledLearner, match_agents  # noqa: F401
from ._spaces import GYMNASIUM, AutoresetMode, Box, Discrete, MultiDiscrete  # noqa: F401
from ._registry import env_specs  # noqa: F401
from ._registry import register as register_envs  # noqa: F401
from ._learn import evaluate  # noqa: F401

if GYMNASIUM:  # pragma: no cover - gymnasium is not in Debian
    register_envs()

__all__ = [
    "__version__", "Agent", "AutoresetMode", "Box", "Config", "ConfigError", "Discrete", "IndexHashTable", "KeepoutGymEnv", "KeepoutGymVectorEnv",
    "KeepoutParallelEnv", "KeepoutVectorEnv", "Learner", "MatrixLearner", "MultiDiscrete", "Observations",
    "TileCoder", "TiledLearner", "config_keys", "derive_seed", "env_specs", "evaluate", "register_envs", "gym_env", "gym_vector_env", "load_config",
    "match_agents", "matrix_game_names", "matrix_learner_names", "matrix_payoffs", "parallel_env", "tiles",
    "tiles_hashed", "tiles_wrap", "vector_env",
]
