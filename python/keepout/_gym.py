"""Keepout for single-agent libraries: one robot is the learner's, every other
robot is played by a keepout agent or a Python function (docs/PYTHON.md,
"Training with the libraries you use")."""

import secrets

import numpy as np

from . import _keepout
from ._config import SEED_MAX, check_integer, load_config
from ._config import shown as _shown
from ._env import KeepoutParallelEnv, KeepoutVectorEnv, Rebuilt, agent_names
from ._learn import match_agents
from ._spaces import AutoresetMode, Box, Discrete, MultiDiscrete

try:  # pragma: no cover - depends on what is installed
    import gymnasium

    _EnvBase = gymnasium.Env
    _VectorEnvBase = gymnasium.vector.VectorEnv
except ImportError:
    _EnvBase = object
    _VectorEnvBase = object

_FROZEN = "random, still, fixed:K, heuristic or ckpt:PATH"


def _player(value, what):
    """a keepout agent name (not a learner: it would learn unseen) or a callable"""
    if callable(value):
        return value
    if not isinstance(value, str) or not value:
        raise TypeError(f"{what}: {_shown(value)}; expected a keepout agent name ({_FROZEN}) or a Python callable")
    if value in _keepout.learner_names():
        raise ValueError(f"{what}: {value!r} is a learner; the other robots play frozen here: expected {_FROZEN}, or "
                         "a Python callable (train the other side with parallel_env or keepout.deep's self-play)")
    return value


def _others(agents, role, opponent, teammates):
    """(the learner's agent, {other agent: name or callable})"""
    if not isinstance(role, str):
        raise TypeError(f"role: {_shown(role)}; expected \"attacker\", \"defender\" or an agent ({', '.join(agents)})")
    me = f"{role}_0" if role in ("attacker", "defender") else role
    if me not in agents:
        raise ValueError(f"role: {role!r}: expected \"attacker\", \"defender\" or an agent ({', '.join(agents)})")
    side = me.split("_")[0]
    mates = [a for a in agents if a.startswith(side + "_") and a != me]
    if mates and teammates is None:
        raise ValueError(f"teammates: the {side}s are a team of {len(mates) + 1}; say who plays "
                         f"{', '.join(mates)} (teammates=\"heuristic\", a keepout agent name, or a callable)")
    players = {}
    opponent = _player(opponent, "opponent")
    if mates:
        teammates = _player(teammates, "teammates")
    for a in agents:
        if a != me:
            players[a] = teammates if a in mates else opponent
    return me, players


def _entropy_seed():
    return secrets.randbits(63)


class _Gymnasium(Rebuilt):
    """what both of keepout's Gymnasium environments have: np_random (a
    Generator seeded by the last reset's seed, a fresh one before), unwrapped,
    and pickling by their arguments"""

    _np_random = None

    @property
    def np_random(self):
        if self._np_random is None:
            self._np_random = np.random.default_rng(_entropy_seed())
        return self._np_random

    @np_random.setter
    def np_random(self, value):
        self._np_random = value

    @property
    def unwrapped(self):
        return self


class KeepoutGymEnv(_Gymnasium, _EnvBase):
    """Keepout as a single-agent Gymnasium environment: the learner drives
    one robot (role "attacker" or "defender" drives robot 0 of that role; an
    agent name such as "attacker_1" a given one), and every other robot is
    played by `opponent` (the other role) or `teammates` (the learner's own
    role, needed in teams): a keepout agent name (random, still, fixed:K,
    heuristic, ckpt:PATH: played frozen, as `keepout play` plays them) or a
    Python callable f(observation, info) -> action, given that robot's own
    observation (laid out as the learner's) and info {"agent", "role",
    "in_play"}, called at each step while that robot is in play.

    The API is Gymnasium's: reset(seed=None, options=None) -> (observation,
    info); step(action) -> (observation, reward, terminated, truncated,
    info); observation_space, action_space, render_mode, render(), close(),
    np_random, metadata, spec, unwrapped. It subclasses gymnasium.Env when
    gymnasium can be imported; otherwise it has the same methods (Debian has
    no gymnasium). The reward is the learner's robot's: with the report's
    terminal reward, +1 or -1 with the step that ends the trial, 0 before
    (reward.kind = "shaped" grades that last reward by the attacker's
    progress; it too comes at the end). reset(seed=s) plays
    as `keepout play --seed s` with the same agents does: the same starts,
    the keepout-named robots seeded alike; reset() goes on from there.

    Other keywords are parallel_env's: config, obs_type, action_type (or
    continuous), action_scale ("mm", or "normalized": the arena as a float32
    [-1, 1] x [-1, 1] box), max_cycles, dtype (float32), normalize,
    agent_indicator, and config overrides. Pickled or deep-copied, it is
    rebuilt from its arguments, as gymnasium's EzPickle environments are
    (reset it before use); its opponents must then be picklable too."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}
    spec = None

    def __init__(self, role="attacker", opponent="random", config=None, render_mode=None, teammates=None,
                 **kwargs):
        self._init_kwargs = dict(role=role, opponent=opponent, config=config, render_mode=render_mode,
                                 teammates=teammates, **kwargs)
        self._env = KeepoutParallelEnv(config=config, render_mode=render_mode, **kwargs)
        self.config = self._env.config
        self.agent, self._players = _others(self._env.possible_agents, role, opponent, teammates)
        self.role = self.agent.split("_")[0]
        self.render_mode = render_mode
        self.metadata = dict(self.metadata, render_fps=self._env.metadata["render_fps"])
        self.observation_space = self._env.observation_space(self.agent)
        self.action_space = self._env.action_space(self.agent)
        self.reward_range = (-float("inf"), float("inf"))
        self._np_random = None
        self._named = {a: n for a, n in self._players.items() if isinstance(n, str)}
        self._build(0)  # a bad name or checkpoint fails here, not at the first reset
        self._agents = None  # keepout's agents for the named robots, built at a seeded reset
        self._observations = None
        self._infos = None

    def _build(self, seed):
        """keepout's agents for the named robots, seeded as `keepout play --seed SEED` seeds them (the
        learner's robot and a callable's hold a placeholder, never asked)"""
        names = [self._named.get(a, "still") for a in self._env.possible_agents]
        roles = {r: [n for a, n in zip(self._env.possible_agents, names) if a.startswith(r + "_")]
                 for r in ("attacker", "defender")}
        built = match_agents(self._env, roles["attacker"], roles["defender"], seed=seed, learning=False)
        return {a: built[a] for a in self._named}

    @property
    def parallel(self):
        """the parallel_env underneath (every robot's view)"""
        return self._env

    def reset(self, seed=None, options=None):
        """a new trial; seed as parallel_env's (and `keepout play --seed`'s),
        the keepout-named robots seeded as play seeds them; without a seed
        the starts and those agents go on (fresh ones at the first reset)"""
        if seed is None and self._agents is None:
            seed = _entropy_seed()
        if seed is not None:
            seed = check_integer(seed, "seed", 0, SEED_MAX)
            self._np_random = np.random.default_rng(seed)
            self._agents = self._build(seed)
        self._observations, self._infos = self._env.reset(seed=seed)
        return self._observations[self.agent], self._info(self._infos[self.agent])

    def _info(self, info):
        return dict(info, agent=self.agent)

    def step(self, action):
        """the learner's action (an index in [0, K), or with
        action_type="continuous" a point (x, y) in mm; None keeps its point),
        the other robots' actions from their players; returns (observation,
        reward, terminated, truncated, info). The reward comes with the step
        that ends the trial: keep that step's transition. After the trial
        ends, call reset()."""
        if self._observations is None:
            raise RuntimeError("step: call reset() first")
        if not self._env.agents:
            raise RuntimeError("step: the trial is over; call reset() first")
        actions = {self.agent: action}
        choices = {}  # keepout's agents choose on their action line, as keepout play plays them
        for a, player in self._players.items():
            if not self._infos[a]["in_play"]:
                continue
            if isinstance(player, str):
                choices[a] = self._agents[a]._choice(self._env)
                if choices[a] == -2:
                    actions[a] = tuple(self._agents[a]._agent.free_point())
            else:
                actions[a] = player(self._observations[a], {"agent": a, "role": a.split("_")[0], "in_play": True})
        observations, rewards, terminations, truncations, infos = self._env._step(actions, choices)
        if not self._env.agents:
            for a in self._named:
                self._agents[a].end(self._env)
        self._observations, self._infos = observations, infos
        return (observations[self.agent], float(rewards[self.agent]), bool(terminations[self.agent]),
                bool(truncations[self.agent]), self._info(infos[self.agent]))

    def render(self):
        return self._env.render()

    def close(self):
        self._env.close()

    def __str__(self):
        return f"<KeepoutGymEnv {self.agent} v {self._players}>"


def gym_env(role="attacker", opponent="random", config=None, render_mode=None, teammates=None, **kwargs):
    """KeepoutGymEnv(role="attacker", opponent="random", config=None,
    render_mode=None, teammates=None, **parallel_env's keywords)"""
    return KeepoutGymEnv(role=role, opponent=opponent, config=config, render_mode=render_mode, teammates=teammates,
                         **kwargs)


class KeepoutGymVectorEnv(_Gymnasium, _VectorEnvBase):
    """num_envs games of KeepoutGymEnv stepped in one call, as a Gymnasium
    vector environment: observations (num_envs, width), actions (num_envs,)
    integer indices, rewards, terminations, truncations (num_envs,), infos
    (below). The other robots are played as in gym_env: keepout agent names run in
    C++ (vector_env's opponents); a callable is called once a step with every
    game's observations of its robot, (num_envs, width), and the info
    {"agent", "role"}, and returns num_envs actions (an index, or -1 to stay).

    autoreset "next-step" (the default, Gymnasium's: the step after a
    trial's end reports the next trial's start, reward 0, its action
    ignored) or "same-step" (the ending step's observation is already the
    next trial's start, as CleanRL-style loops and Gymnasium before 1.0
    expect). reset(seed=s): game e starts as gym_env().reset(seed =
    derive_seed(s, e)) does. Discrete actions only.

    As Gymnasium's VectorEnv: metadata["autoreset_mode"] is its
    AutoresetMode (NEXT_STEP or SAME_STEP); infos are per game, each key an
    array of num_envs with its "_key" mask: at the games whose trial ended
    this step, "attacker_won" (empty at other steps); the arrays returned
    are copies (copy=False: the env's own buffers, refilled at every step,
    as SyncVectorEnv(copy=False) gives).
    Actions are checked before they are cast: an integer array in [-1, K)."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}
    spec = None

    def __init__(self, num_envs, role="attacker", opponent="random", config=None, teammates=None,
                 autoreset="next-step", obs_type="features", max_cycles=0, dtype=np.float32, normalize=False,
                 agent_indicator=False, copy=True, **overrides):
        self._init_kwargs = dict(num_envs=num_envs, role=role, opponent=opponent, config=config, teammates=teammates,
                                 autoreset=autoreset, obs_type=obs_type, max_cycles=max_cycles, dtype=dtype,
                                 normalize=normalize, agent_indicator=agent_indicator, copy=copy, **overrides)
        if not isinstance(copy, (bool, np.bool_)):
            raise TypeError(f"copy: {_shown(copy)} is a {type(copy).__name__}; expected True or False")
        self.copy = bool(copy)
        self._np_random = None
        num_envs = check_integer(num_envs, "num_envs", 1, 2 ** 31 - 1)
        cfg = load_config(config, **overrides)
        agents = agent_names(cfg)
        self.agent, players = _others(agents, role, opponent, teammates)
        self.role = self.agent.split("_")[0]
        named = {a: n for a, n in players.items() if isinstance(n, str)}
        self._callables = {a: f for a, f in players.items() if not isinstance(f, str)}
        self._env = KeepoutVectorEnv(num_envs, cfg, obs_type=obs_type, max_cycles=max_cycles,
                                     opponents=named or None, autoreset=autoreset, dtype=dtype, normalize=normalize,
                                     agent_indicator=agent_indicator)
        self.config = cfg
        self.num_envs = num_envs
        self.autoreset = autoreset
        self.metadata = dict(self.metadata, autoreset_mode=AutoresetMode.NEXT_STEP if autoreset == "next-step"
                             else AutoresetMode.SAME_STEP)
        self.render_mode = None
        self._column = agents.index(self.agent)
        layout = self._env.observations_layout
        self.single_observation_space = layout.space(self._column)
        self.single_action_space = Discrete(cfg.actions)
        w = layout.widths[self._column]
        self._width = w
        sp = self.single_observation_space
        self.observation_space = Box(np.broadcast_to(sp.low, (num_envs, w)), np.broadcast_to(sp.high, (num_envs, w)),
                                     dtype=sp.dtype)
        self.action_space = MultiDiscrete(np.full(num_envs, cfg.actions))
        self._actions = np.full((num_envs, len(agents)), -1, dtype=np.int32)
        self._obs = None
        self._columns = {a: agents.index(a) for a in self._callables}

    def _out(self, x):
        return x.copy() if self.copy else x

    def _info(self, rewards=None, done=None):
        """per game, each key with its "_key" mask (gymnasium's vector infos):
        at the games whose trial ended this step, "attacker_won" """
        if done is None or not done.any():
            return {}
        won = np.zeros(self.num_envs, dtype=bool)
        won[done] = rewards[done, 0] > 0
        return {"attacker_won": won, "_attacker_won": done.copy()}

    def reset(self, seed=None, options=None):
        """every game anew (seed None: a fresh one); returns (observations, infos)"""
        if seed is None:
            seed = _entropy_seed()
        seed = check_integer(seed, "seed", 0, SEED_MAX)
        self.action_space.seed(_keepout.derive_seed(seed, 1000))
        self._np_random = np.random.default_rng(seed)
        self._obs = self._env.reset(seed)
        return self._out(self._obs[:, self._column, :self._width]), self._info()

    def _check(self, a, what):
        """an integer array of num_envs actions in [-1, K), checked before any cast"""
        a = np.asarray(a)
        if a.shape != (self.num_envs,):
            raise ValueError(f"{what}: shape {a.shape}; expected (num_envs,) = ({self.num_envs},)")
        if a.dtype.kind not in "iu":
            raise TypeError(f"{what}: an array of {a.dtype}; expected integers (action indices, -1 to stay)")
        bad = (a < -1) | (a >= self.single_action_space.n)
        if bad.any():
            e = int(np.argmax(bad))
            raise ValueError(f"{what}[{e}]: {int(a[e])} is out of range; expected an action index in "
                             f"[0, {int(self.single_action_space.n)}) or -1 (stay)")
        return a

    def step(self, actions):
        """actions (num_envs,) integers in [0, K) (or -1 to stay); returns
        (observations, rewards, terminations, truncations, infos)"""
        if self._obs is None:
            raise RuntimeError("step: call reset() first")
        self._actions[:, self._column] = self._check(actions, "actions")
        for agent, f in self._callables.items():
            i = self._columns[agent]
            got = f(self._obs[:, i, :self._env.observations_layout.widths[i]],
                    {"agent": agent, "role": agent.split("_")[0]})
            try:
                got = self._check(got, f"the player of {agent}'s actions")
            except (TypeError, ValueError) as e:
                raise ValueError(f"{e}; the player of {agent} returned {_shown(got)}: expected {self.num_envs} "
                                 "integer actions, one a game") from None
            self._actions[:, i] = got
        obs, rewards, terminated, truncated = self._env.step(self._actions)
        self._obs = obs
        info = self._info(rewards, terminated | truncated)
        return (self._out(obs[:, self._column, :self._width]), self._out(rewards[:, self._column]),
                self._out(terminated), self._out(truncated), info)

    def render(self):
        return None

    def close(self, **kwargs):
        self._env.close()


def gym_vector_env(num_envs, role="attacker", opponent="random", config=None, **kwargs):
    """KeepoutGymVectorEnv(num_envs, role="attacker", opponent="random",
    config=None, teammates=None, autoreset="next-step", obs_type, max_cycles,
    dtype, normalize, agent_indicator, **config overrides)"""
    return KeepoutGymVectorEnv(num_envs, role=role, opponent=opponent, config=config, **kwargs)
