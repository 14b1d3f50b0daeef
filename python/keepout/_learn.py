"""keepout's agents on a Python environment, and its learners on anyone's
feature vectors (docs/PYTHON.md)."""

import os

import numpy as np

from . import _keepout
from ._config import SEED_MAX, check_integer, load_config, override_strings

# what the learners take: the keys of a [learner.attacker] table (keepout config --dump)
Learner = _keepout.Learner


class Agent:
    """One of keepout's own agents playing one agent of a KeepoutParallelEnv:
    random, still, fixed:K, heuristic, grawolf, pg, sarsa, or ckpt:PATH (a
    checkpoint that the command line wrote, or that save() writes). A learner
    learns as it plays unless learning=False.

        action = agent.act(env)  # its decision in env's current observation
        agent.end(env)           # once the trial is over: its final reward

    Built alone it is seeded `seed`. A learner of a team that cooperates
    (cooperation.attacker or .defender not "independent") cannot be built
    alone: match_agents builds the team whole, as keepout play does. With
    learning=False a learner plays frozen (a fresh one its initial policy,
    by learn.evaluation), as keepout's evaluations play it."""

    def __init__(self, env, name, agent="attacker_0", seed=1, learning=True, _core=None):
        self.env_agent = agent
        if agent not in env.possible_agents:
            raise ValueError(f"agent {agent!r}: the env's agents are {', '.join(env.possible_agents)}")
        self._index = env.possible_agents.index(agent)
        role = agent.split("_")[0]
        self._actions = env.config.actions
        self._agent = _core if _core is not None else \
            _keepout.Agent(env.config, name, role, check_integer(seed, "seed", 0, SEED_MAX), bool(learning))
        if _core is None and not learning:
            _freeze(self._agent)

    @property
    def name(self):
        return self._agent.name

    def act(self, env):
        """its action in env's current state (None when it is out of play);
        with action_type="continuous", the navigation point it heads for,
        clipped into the arena as the robot's own walls would stop it (an
        action-line point may lie beyond the arena's edge), and with
        action_scale="normalized" in [-1, 1]"""
        a = self._agent.act(env.core, self._index)
        if env.action_type == "continuous":
            if a == -2:
                x, y = self._agent.free_point()
            elif a >= 0:
                x, y = env.core.action_line(self._index)[a]
            else:
                return None
            w, h = env.config.arena_mm
            x, y = min(max(float(x), 0.0), w), min(max(float(y), 0.0), h)
            if env.action_scale == "normalized":
                return (np.float32(2.0 * x / w - 1.0), np.float32(2.0 * y / h - 1.0))
            return (x, y)
        return None if a < 0 else a

    def _choice(self, env):
        """its raw choice: an action index on its action line, -1 (stay) or -2
        (its free point, then free_point()), as keepout play plays it"""
        return self._agent.act(env.core, self._index)

    def end(self, env):
        self._agent.end(env.core, self._index)

    def save(self, path):
        """a checkpoint `keepout play --attacker ckpt:PATH` reads; False for an
        agent with nothing learned to save"""
        return self._agent.save(os.fspath(path))

    def set_frozen(self, frozen):
        self._agent.set_frozen(bool(frozen))

    def last_policy(self):
        """a learner's action probabilities at its last decision, else None"""
        return self._agent.last_policy(self._actions)


def _freeze(core):
    """a learner (a fresh one too) played frozen, as FrozenPlay plays it; nothing for one that does not learn"""
    try:
        core.set_frozen(True)
    except ValueError:  # "does not learn"
        pass


def match_agents(env, attacker="random", defender="random", seed=1, learning=True):
    """{agent: Agent} built and seeded as `keepout play --seed SEED` builds
    them (by the same C++ builder: a team whole, cooperation.* applied).
    attacker and defender: one name for the whole team, or a list of one name
    per member. learning=False: every learner plays frozen (a fresh one its
    initial policy), as keepout's evaluations play it."""
    names = []
    for role, given in (("attacker", attacker), ("defender", defender)):
        members = [a for a in env.possible_agents if a.startswith(role + "_")]
        given = [given] * len(members) if isinstance(given, str) else list(given)
        if len(given) != len(members) or not all(isinstance(n, str) for n in given):
            raise ValueError(f"{role}: expected a name, or a list of {len(members)} names (one per {role})")
        names += given
    cores = _keepout.match_agents(env.config, names, check_integer(seed, "seed", 0, SEED_MAX), bool(learning))
    if not learning:
        for core in cores:
            _freeze(core)
    return {a: Agent(env, names[i], a, _core=cores[i]) for i, a in enumerate(env.possible_agents)}


def evaluate(config=None, attacker="random", defender="random", trials=1000, seed=1, policy=None):
    """A match played frozen, as every keepout command evaluates (the
    library's evaluate_frozen: train's frozen points, keepout.deep's curve,
    an experiment's evaluation): every learner frozen (a fresh one plays its
    initial policy), acting by `policy` ("sample" or "greedy"; None: the
    config's evaluation.policy), the match built and seeded as `keepout play
    --seed SEED` builds it. Returns {"trials", "attacker_wins",
    "attacker_win_fraction", "policy"}."""
    cfg = load_config(config)
    trials = check_integer(trials, "trials", 1, 2 ** 63 - 1)
    seed = check_integer(seed, "seed", 0, SEED_MAX)
    policy = cfg.evaluation if policy is None else policy
    for what, name in (("attacker", attacker), ("defender", defender)):
        if not isinstance(name, str) or not name:
            raise TypeError(f"{what}: {name!r}; expected an agent name (random, heuristic, grawolf, ckpt:PATH, ...)")
    wins = _keepout.play_frozen(cfg, attacker, defender, trials, seed, policy)
    return {"trials": trials, "attacker_wins": wins, "attacker_win_fraction": wins / trials, "policy": policy}


def _learner(kind, actions, features_per_action, params, seed, settings):
    strings = override_strings(settings)
    return _keepout.Learner(kind, actions, features_per_action, params, seed, strings)


class TiledLearner:
    """GraWoLF, PG or SARSA(lambda) on any environment's feature vectors: the
    features, divided by `widths` (a tile's width in each), are tile coded
    with num_tilings tilings into memory_size parameters, each action its own
    tiles (keepout's fast mode, hashed: nothing to store but the learner).

        learner = keepout.TiledLearner("grawolf", actions=3, widths=[0.5, 0.5])
        a = learner.start(x)
        a = learner.step(reward, x)  # ... each decision
        learner.end(reward)

    settings: the keys of [learner.attacker] (alpha, gamma, lambda_, ...; see
    `keepout config --dump`), as keywords; "lambda" is written lambda_."""

    def __init__(self, kind, actions, widths, num_tilings=8, memory_size=1 << 16, seed=1, wrap_widths=None,
                 **settings):
        self.actions = check_integer(actions, "actions", 1, 64)
        self.widths = np.asarray(widths, dtype=np.float64)
        if self.widths.ndim != 1 or self.widths.size == 0 or np.any(~(self.widths > 0)) or \
                np.any(~np.isfinite(self.widths)):
            raise ValueError("widths: expected one positive, finite width per feature")
        self.num_tilings = check_integer(num_tilings, "num_tilings", 1, 64)
        # as tiles.memory_size: the learner keeps several vectors of this many doubles
        self.memory_size = check_integer(memory_size, "memory_size", 1, 1 << 26)
        self.wrap_widths = [] if wrap_widths is None else \
            [check_integer(w, "wrap_widths", 0, 2 ** 31 - 1) for w in wrap_widths]
        if self.wrap_widths and len(self.wrap_widths) != self.widths.size:
            raise ValueError(f"wrap_widths: {len(self.wrap_widths)} for {self.widths.size} features")
        settings = {("lambda" if k == "lambda_" else k): v for k, v in settings.items()}
        self.learner = _learner(kind, self.actions, self.num_tilings, self.memory_size,
                                check_integer(seed, "seed", 0, SEED_MAX), settings)

    def phi(self, x):
        """the active indices of every action in state x (actions x num_tilings)"""
        try:
            x = np.asarray(x, dtype=np.float64)
        except (TypeError, ValueError):
            raise TypeError(f"x: expected {self.widths.size} numbers") from None
        if x.shape != self.widths.shape:
            raise ValueError(f"x: shape {x.shape}; expected {self.widths.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError(f"x: {x.tolist()} is not finite")
        scaled = list(x / self.widths)
        out = np.empty(self.actions * self.num_tilings, dtype=np.uint32)
        for a in range(self.actions):
            out[a * self.num_tilings:(a + 1) * self.num_tilings] = _keepout.tiles_hashed(
                self.memory_size, self.num_tilings, scaled, self.wrap_widths, [a])
        return out

    def start(self, x):
        return self.learner.start(self.phi(x))

    def step(self, reward, x, tau=1.0):
        return self.learner.step(float(reward), self.phi(x), float(tau))

    def end(self, reward, tau=1.0):
        self.learner.end(float(reward), float(tau))

    def policy(self, x):
        return np.asarray(self.learner.policy(self.phi(x)))

    def q_values(self, x):
        return np.asarray(self.learner.q_values(self.phi(x)))

    @property
    def frozen(self):
        return self.learner.frozen

    @frozen.setter
    def frozen(self, value):
        self.learner.frozen = bool(value)

    def save(self, path):
        """the learner's state (not a keepout game checkpoint: that is Agent.save)"""
        tmp = os.fspath(path) + ".partial"
        with open(tmp, "wb") as f:
            f.write(b"keepout-tiled-learner\n")
            f.write(self.learner.save())
        os.replace(tmp, path)

    def load(self, path):
        with open(path, "rb") as f:
            data = f.read()
        head = b"keepout-tiled-learner\n"
        if not data.startswith(head):
            raise ValueError(f"{os.fspath(path)}: not a keepout TiledLearner file")
        try:
            self.learner.load(data[len(head):])
        except RuntimeError as e:
            raise ValueError(f"{os.fspath(path)}: {e}") from None




class TileCoder:
    """tiles3 as an object: num_tilings tilings into an index hash table of
    `size` entries (tiles3's IHT: the same indices as Sutton's tiles3 for the
    same calls in the same order), or hashed=True for keepout's fast mode (the
    coordinates hashed straight into [0, size): no table, nothing to keep).

        coder = keepout.TileCoder(8, 4096)
        coder.tiles([x / 0.5, y / 0.5], [action])   # 8 indices
    """

    def __init__(self, num_tilings, size, hashed=False):
        self.num_tilings = int(num_tilings)
        self.size = int(size)
        self.hashed = bool(hashed)
        if self.num_tilings < 1:
            raise ValueError(f"num_tilings {num_tilings}: expected at least 1")
        self.iht = None if self.hashed else _keepout.IndexHashTable(self.size)

    def tiles(self, floats, ints=()):
        return self.tiles_wrap(floats, [], ints) if self.hashed else \
            _keepout.tiles(self.iht, self.num_tilings, [float(f) for f in floats], [int(i) for i in ints])

    def tiles_wrap(self, floats, wrap_widths, ints=()):
        floats = [float(f) for f in floats]
        wrap_widths = [int(w) for w in wrap_widths]
        ints = [int(i) for i in ints]
        if self.hashed:
            return _keepout.tiles_hashed(self.size, self.num_tilings, floats, wrap_widths, ints)
        return _keepout.tiles_wrap(self.iht, self.num_tilings, floats, wrap_widths, ints)

    @property
    def count(self):
        """the tuples the table holds (hashed: None)"""
        return None if self.hashed else self.iht.count()


__all__ = ["Agent", "Learner", "TileCoder", "TiledLearner", "evaluate", "match_agents", "load_config"]
