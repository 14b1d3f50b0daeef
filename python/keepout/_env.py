"""Keepout as a PettingZoo Parallel environment, and many games stepped at
once on numpy arrays (docs/PYTHON.md)."""

import math
import os

import numpy as np

from . import _keepout
from ._config import SEED_MAX, check_integer, load_config
from ._config import shown as _shown
from ._spaces import Box, Discrete

_DTYPES = {np.dtype(np.float32): np.float32, np.dtype(np.float64): np.float64}


def observation_scale(config, width):
    """the scale of each of the first `width` features that brings it into
    [-1, 1]: distances by the arena's diagonal, angles by pi, speeds by the
    faster robot's top speed (attacker.max_speed_mm_s, defender.max_speed_mm_s);
    from the library's one observation spec (feature_spec)"""
    return _keepout.feature_spec(config, "attacker", width > 7)["scale"][:width].copy()


def agent_names(config):
    """the agents of a game: "attacker_0".. then "defender_0".. (robot i is agent i)"""
    return [f"attacker_{i}" for i in range(config.attackers)] + [f"defender_{i}" for i in range(config.defenders)]


def _dtype_of(dtype):
    try:
        d = np.dtype(dtype)
    except TypeError:
        d = None
    if d not in _DTYPES:
        raise TypeError(f"dtype: {_shown(dtype)}; expected numpy.float32 (the default, as Gymnasium's Box) or "
                        "numpy.float64")
    return _DTYPES[d]


class Observations:
    """What each agent observes, laid out for a network: the game's values
    (features or raw, as the C++ environment writes them, float64, padded
    with zeros to the widest agent's) clipped to their bounds, divided by
    their scale if normalize, then with agent_indicator the agent's role
    (attacker 1 0, defender 0 1) and in teams its index in its role (one-hot,
    one place a member of the larger team), every agent padded to one width;
    finally cast to dtype.

    Bounds (docs/PYTHON.md): distances [0, the arena's diagonal], angles
    [-pi, pi], speeds [0, that robot's top speed]; raw positions the arena,
    velocities [-top, top], the time [0, rules.time_limit_s]. The game's own
    values never leave them; only tracking noise (observation.*) can, and
    clipping then keeps the observation in its space. normalize divides by
    observation_scale (raw: positions by the arena's width and height,
    velocities by the top speed, the time by the limit), so every value is in
    [-1, 1]. Names, bounds and scales are the library's one observation spec
    (_keepout.observation_spec; include/keepout/observation.h)."""

    def __init__(self, config, obs_type, roles, sizes, dtype=np.float32, normalize=False, agent_indicator=False):
        self.dtype = _dtype_of(dtype)
        if not isinstance(normalize, (bool, np.bool_)):
            raise TypeError(f"normalize: {_shown(normalize)} is a {type(normalize).__name__}; expected True or False")
        if not isinstance(agent_indicator, (bool, np.bool_)):
            raise TypeError(f"agent_indicator: {_shown(agent_indicator)} is a {type(agent_indicator).__name__}; "
                            "expected True or False")
        self.normalize, self.agent_indicator = bool(normalize), bool(agent_indicator)
        agents, width = len(sizes), max(sizes)
        # the library's one observation spec (observation_spec): each agent's
        # bounds and scales, padded to the widest agent's
        low, high = np.zeros((agents, width)), np.zeros((agents, width))
        scale = np.ones((agents, width))
        for i, n in enumerate(sizes):
            spec = _keepout.observation_spec(config, obs_type, i)
            if len(spec["names"]) != n:
                raise RuntimeError(f"agent {i}: the spec has {len(spec['names'])} values, the environment writes {n}")
            low[i, :n], high[i, :n], scale[i, :n] = spec["low"], spec["high"], spec["scale"]
        self.low, self.high = low, high  # of the game's values, before scaling
        self._scale = scale if self.normalize else None
        self.raw_width = width
        # the indicator's columns: the role, then the index in it when a team has more than one robot
        members = [sum(1 for r in roles[:i] if r == role) for i, role in enumerate(roles)]
        places = max(members) + 1 if max(members) > 0 else 0
        self.indicator = np.zeros((agents, 2 + places) if self.agent_indicator else (agents, 0))
        if self.agent_indicator:
            for i, role in enumerate(roles):
                self.indicator[i, 0 if role == "attacker" else 1] = 1.0
                if places:
                    self.indicator[i, 2 + members[i]] = 1.0
        self.width = width + self.indicator.shape[1]
        self.widths = [self.width] * agents if self.agent_indicator else list(sizes)
        lo, hi = (low / scale, high / scale) if self.normalize else (low, high)
        self._bounds = np.concatenate([lo, self.indicator], axis=1), np.concatenate([hi, self.indicator], axis=1)
        # as the environment does nothing to the C++ values but clip them in place
        self.identity = self.dtype is np.float64 and not self.normalize and not self.agent_indicator

    def space(self, i):
        """agent i's observation space: a Box of its width with the bounds above"""
        n = self.widths[i]  # beyond its own width, a row without the indicator is padding
        lo, hi = self._bounds[0][i, :n], self._bounds[1][i, :n]
        return Box(lo.astype(self.dtype), hi.astype(self.dtype), dtype=self.dtype)

    def buffer(self, shape):
        """an array for transform's out: shape + (agents, width) of dtype"""
        return np.zeros(tuple(shape) + (len(self.widths), self.width), dtype=self.dtype)

    def transform(self, raw, out=None):
        """raw (..., agents, raw_width) float64 as the C++ environment wrote
        it (clipped in place); returns out (..., agents, width) of dtype
        (raw itself when there is nothing to change)"""
        np.clip(raw, self.low, self.high, out=raw)
        if self.identity:
            return raw
        if out is None:
            out = self.buffer(raw.shape[:-2])
        values = out[..., :self.raw_width]
        if self._scale is not None:
            np.divide(raw, self._scale, out=values, casting="same_kind")
        else:
            values[...] = raw
        out[..., self.raw_width:] = self.indicator
        return out


ACTION_SCALES = ("mm", "normalized")


class Rebuilt:
    """pickled and deep-copied as the arguments it was built from
    (self._init_kwargs), as gymnasium's EzPickle environments are: the copy
    is a fresh environment of the same game, to be reset before use"""

    def __getstate__(self):
        return {"kwargs": self._init_kwargs}

    def __setstate__(self, state):
        self.__init__(**state["kwargs"])


def _whole_index(act):
    """act as an int if it is an integer action: an int, a numpy integer or a 0-d integer array (as
    gymnasium's Discrete.contains takes them; not a bool); else None"""
    if isinstance(act, np.ndarray) and act.shape == () and act.dtype.kind in "iu":
        return int(act)
    if isinstance(act, (bool, np.bool_)) or not isinstance(act, (int, np.integer)):
        return None
    return int(act)


class HumanWindow:
    """render_mode="human": the scene in a window (tkinter), redrawn at each
    reset and step; a clear error where there is no display or no tkinter"""

    def __init__(self, title):
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise RuntimeError('render_mode="human" needs a display, and neither DISPLAY nor WAYLAND_DISPLAY is '
                               'set; use render_mode="rgb_array" (frames as arrays) or keepout view')
        try:
            import tkinter
        except ImportError:
            raise RuntimeError('render_mode="human" draws in a tkinter window: apt-get install python3-tk (or use '
                               'render_mode="rgb_array")') from None
        self._tk = tkinter
        self.title = title
        self.root = None

    def show(self, frame):
        h, w, _ = frame.shape
        if self.root is None:
            try:
                self.root = self._tk.Tk()
            except self._tk.TclError as e:
                raise RuntimeError(f'render_mode="human": cannot open a window on the display: {e}') from None
            self.root.title(self.title)
            self.label = self._tk.Label(self.root)
            self.label.pack()
        ppm = b"P6 %d %d 255\n" % (w, h) + np.ascontiguousarray(frame, dtype=np.uint8).tobytes()
        self.image = self._tk.PhotoImage(data=ppm, format="PPM")
        self.label.configure(image=self.image)
        self.root.update()

    def close(self):
        if self.root is not None:
            try:
                self.root.destroy()
            except self._tk.TclError:
                pass
            self.root = None


class KeepoutParallelEnv(Rebuilt):
    """One game of Keepout, every agent acting at once each decision period.

    Follows PettingZoo's ParallelEnv: agents, possible_agents, reset, step,
    observation_space, action_space, render, close, state. Agents are
    "attacker_0".. then "defender_0".. (robot i is agent i). An attacker a
    defender touches leaves play but stays in `agents` until the trial ends,
    its actions ignored (infos[a]["in_play"] is False): in the report's game
    its reward, its team's outcome, comes at the end. Once the trial ends
    (terminations: the ball reached, every attacker impeded, or the time
    limit T0; truncations: max_cycles decisions) every agent leaves `agents`.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "name": "keepout_v0", "is_parallelizable": True}

    def __init__(self, config=None, render_mode=None, obs_type="features", action_type=None,
                 max_cycles=0, continuous=None, dtype=np.float32, normalize=False, agent_indicator=False,
                 action_scale="mm", **overrides):
        # what pickling and copying rebuild it from (as gymnasium's EzPickle does)
        self._init_kwargs = dict(config=config, render_mode=render_mode, obs_type=obs_type, action_type=action_type,
                                 max_cycles=max_cycles, continuous=continuous, dtype=dtype, normalize=normalize,
                                 agent_indicator=agent_indicator, action_scale=action_scale, **overrides)
        if render_mode not in (None, "human", "rgb_array"):
            raise ValueError(f'render_mode {render_mode!r}: expected None, "human" or "rgb_array"')
        if action_scale not in ACTION_SCALES:
            raise ValueError(f'action_scale {action_scale!r}: expected "mm" (points in mm) or "normalized" (the '
                             f'arena as [-1, 1] x [-1, 1], float32)')
        # continuous=True/False, PettingZoo's common keyword, is action_type by another name
        if continuous is not None:
            if not isinstance(continuous, (bool, np.bool_)):
                raise TypeError(f"continuous: {_shown(continuous)} is a {type(continuous).__name__}; expected True "
                                f'(action_type="continuous") or False (action_type="discrete")')
            implied = "continuous" if continuous else "discrete"
            if action_type is not None and action_type != implied:
                raise ValueError(f"continuous={bool(continuous)} and action_type={action_type!r} disagree; give one "
                                 f"of them")
            action_type = implied
        if action_type is None:
            action_type = "discrete"
        if action_type not in ("discrete", "continuous"):
            raise ValueError(f'action_type {action_type!r}: expected "discrete" or "continuous"')
        self.config = load_config(config, **overrides)
        self.render_mode = render_mode
        self.obs_type = obs_type
        self.action_type = action_type
        self.action_scale = action_scale
        self.max_cycles = check_integer(max_cycles, "max_cycles", 0, 2 ** 31 - 1)
        self._env = _keepout.Env(self.config, obs_type, self.max_cycles)
        cfg = self.config
        self.possible_agents = agent_names(cfg)
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self.agents = []
        self.metadata = dict(self.metadata, render_fps=1.0 / cfg.decision_period_s)
        w, h = cfg.arena_mm
        roles = [a.split("_")[0] for a in self.possible_agents]
        self.observations_layout = Observations(cfg, obs_type, roles,
                                                [self._env.obs_size(i) for i in range(len(roles))], dtype,
                                                normalize, agent_indicator)
        self._observation_spaces = {}
        self._action_spaces = {}
        for i, a in enumerate(self.possible_agents):
            self._observation_spaces[a] = self.observations_layout.space(i)
            if action_type == "discrete":
                self._action_spaces[a] = Discrete(cfg.actions)
            elif action_scale == "normalized":
                self._action_spaces[a] = Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
            else:
                self._action_spaces[a] = Box(np.zeros(2), np.array([w, h]), dtype=np.float64)
        robots = cfg.attackers + cfg.defenders
        # per robot x, y in the arena, vx, vy within its top speed, in play 0 or 1; the time within the limit
        low, high = [], []
        for i in range(robots):
            top = cfg.max_speed_mm_s[0 if i < cfg.attackers else 1]
            low += [0.0, 0.0, -top, -top, 0.0]
            high += [w, h, top, top, 1.0]
        self.state_space = Box(np.array(low + [0.0]), np.array(high + [cfg.time_limit_s]), dtype=np.float64)
        self._window = HumanWindow(f"keepout: {self.metadata['name']}") if render_mode == "human" else None
        self._index_buffer = [0] * robots
        self._point_buffer = [(0.0, 0.0)] * robots

    @property
    def num_agents(self):
        return len(self.agents)

    @property
    def max_num_agents(self):
        return len(self.possible_agents)

    @property
    def observation_spaces(self):
        return dict(self._observation_spaces)

    @property
    def action_spaces(self):
        return dict(self._action_spaces)

    @property
    def unwrapped(self):
        return self

    def observation_space(self, agent):
        return self._observation_spaces[agent]

    def action_space(self, agent):
        return self._action_spaces[agent]

    def _observations(self):
        rows = self.observations_layout.transform(self._env.observations())
        widths = self.observations_layout.widths
        return {a: rows[i, :widths[i]] for i, a in enumerate(self.possible_agents)}

    def _infos(self):
        in_play = self._env.in_play()
        return {a: {"in_play": in_play[i], "role": a.split("_")[0]} for i, a in enumerate(self.possible_agents)}

    def reset(self, seed=None, options=None):
        """A new trial. seed: its start positions are those of `keepout play
        --seed SEED`'s first trial (and reset() without a seed then goes on as
        play's next trials do); None: the generator goes on (a fresh one at
        the first reset). options: unused."""
        if seed is not None:
            seed = check_integer(seed, "seed", 0, SEED_MAX)
            for i, a in enumerate(self.possible_agents):
                self._action_spaces[a].seed(_keepout.derive_seed(seed, 1000 + i))
        self._env.reset(seed)
        self.agents = list(self.possible_agents)
        out = self._observations(), self._infos()
        if self._window is not None:
            self._window.show(self._env.render())
        return out

    def _discrete(self, agent, act):
        a = _whole_index(act)
        if a is None:
            raise TypeError(f"actions[{agent!r}]: {_shown(act)} is a {type(act).__name__}; expected an action index, "
                            f"an integer in [0, {self.config.actions})")
        if not 0 <= a < self.config.actions:
            raise ValueError(f"actions[{agent!r}]: {a} is out of range; expected an action index in "
                             f"[0, {self.config.actions}) (or leave the agent out to keep its point)")
        return a

    def _point(self, agent, act):
        w, h = self.config.arena_mm
        normalized = self.action_scale == "normalized"
        unit = "" if normalized else " mm"
        try:
            x, y = act
        except (TypeError, ValueError):
            raise TypeError(f"actions[{agent!r}]: {_shown(act)}: expected a navigation point (x, y)"
                            f"{' in [-1, 1]' if normalized else ' in mm'}") from None
        for v in (x, y):
            if isinstance(v, (bool, np.bool_, str, bytes)) or not isinstance(v, (int, float, np.integer, np.floating)):
                raise TypeError(f"actions[{agent!r}]: {_shown(act)}: expected (x, y), two numbers{unit}")
        x, y = float(x), float(y)
        lo, hx, hy = (-1.0, 1.0, 1.0) if normalized else (0.0, w, h)
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"actions[{agent!r}]: ({x}, {y}) is not finite; expected a point of the arena, "
                             f"[{lo:g}, {hx:g}] x [{lo:g}, {hy:g}]{unit}")
        if not (lo <= x <= hx and lo <= y <= hy):
            raise ValueError(f"actions[{agent!r}]: ({x:g}, {y:g}) is off the arena; expected a point in "
                             f"[{lo:g}, {hx:g}] x [{lo:g}, {hy:g}]{unit}")
        if normalized:  # [-1, 1] onto [0, w] x [0, h]
            x, y = min(max((x + 1.0) * 0.5 * w, 0.0), w), min(max((y + 1.0) * 0.5 * h, 0.0), h)
        return x, y

    def step(self, actions):
        """actions: {agent: action} for the agents in play (an action index,
        an integer in [0, K), or with action_type="continuous" a navigation
        point (x, y) in mm inside the arena); a missing agent (or None) keeps
        the navigation point it has. An unknown agent, or an action of the
        wrong type or out of range, is an error naming the agent: nothing is
        stepped. The reward comes at the trial's last step (rewards[agent]
        +1 or -1 with terminations True, 0 at every earlier step): keep
        that step's transition, or nothing is learned. reward.kind =
        "shaped" grades that last reward by the attacker's progress
        (docs/MODEL.md); it too comes at the end."""
        return self._step(actions, None)

    def _step(self, actions, indices):
        """step with, for the agents in `indices`, an action index on the
        agent's action line (-1 stay, -2 its free point given in actions)
        whatever the action type: keepout's own agents' choices, played as
        `keepout play` plays them (gym_env's opponents)"""
        if not self.agents:
            raise RuntimeError("step: no agents in play; call reset() first")
        if actions is None:
            actions = {}
        if not isinstance(actions, dict):
            raise TypeError(f"step: actions is a {type(actions).__name__}; expected a dict {{agent: action}}")
        unknown = [a for a in actions if a not in self._index]
        if unknown:
            raise ValueError(f"step: unknown agent {_shown(unknown[0])}; the agents are {', '.join(self.possible_agents)}")
        index, points = self._index_buffer, self._point_buffer
        continuous = self.action_type == "continuous"
        free = False
        for i, a in enumerate(self.possible_agents):
            act = actions.get(a)
            if indices is not None and a in indices:
                index[i] = indices[a]
                if index[i] == -2:
                    points[i] = tuple(float(v) for v in act)
                    free = True
            elif act is None:
                index[i] = -1
            elif continuous:
                points[i] = self._point(a, act)
                index[i] = -2
            else:
                index[i] = self._discrete(a, act)
        self._env.step(index, points if continuous or free else [])
        rewards_list = self._env.rewards()
        over = self._env.over
        terminated = self._env.terminated
        truncated = self._env.truncated
        observations = self._observations()
        infos = self._infos()
        rewards = {a: rewards_list[self._index[a]] for a in self.agents}
        terminations = {a: terminated for a in self.agents}
        truncations = {a: truncated for a in self.agents}
        if over:
            outcome = self._env.outcome
            for a in self.agents:
                infos[a]["outcome"] = outcome
        observations = {a: observations[a] for a in self.agents}
        infos = {a: infos[a] for a in self.agents}
        if over:
            self.agents = []
        if self._window is not None:
            self._window.show(self._env.render())
        return observations, rewards, terminations, truncations, infos

    def render(self):
        """the scene as an RGB array (height, width, 3) with render_mode
        "rgb_array"; with "human" it is drawn in the window (as reset and
        step draw it) and None returned; None without a render mode"""
        if self.render_mode is None:
            return None
        if self._window is not None:
            self._window.show(self._env.render())
            return None
        return self._env.render()

    def state(self):
        """per robot x, y (mm), vx, vy (mm/s), in play (1 or 0); then the time (s)"""
        return self._env.state()

    def close(self):
        if self._window is not None:
            self._window.close()

    # what keepout itself knows of the trial
    @property
    def core(self):
        """the C++ environment (keepout._keepout.Env) behind this one"""
        return self._env


def parallel_env(config=None, render_mode=None, **kwargs):
    """KeepoutParallelEnv(config, render_mode, obs_type="features",
    action_type="discrete", max_cycles=0, continuous=None, dtype=numpy.float32,
    normalize=False, agent_indicator=False, **config overrides);
    continuous=True or False is action_type "continuous" or "discrete", as
    PettingZoo's environments spell it"""
    return KeepoutParallelEnv(config=config, render_mode=render_mode, **kwargs)


class KeepoutVectorEnv(Rebuilt):
    """num_envs games stepped in one call (the GIL released), on arrays:
    observations (num_envs, agents, obs_width), rewards (num_envs, agents),
    terminated and truncated (num_envs). With autoreset="next-step" (the
    default, as gymnasium's vector environments do) a game that ended is reset
    at the next step, which then reports its start (rewards 0) and ignores its
    actions; with "same-step" it is reset in the step that ends it: that step's
    rewards and terminated report the end, and its observation is the new
    trial's start (as CleanRL-style training loops expect).

    opponents: {role: name} or {agent: name}, keepout agents that play those
    robots in every game, frozen, each seeded from its game's seed (random,
    still, fixed:K, heuristic, ckpt:PATH); their columns of the actions are
    ignored. The arrays returned are the env's own buffers, refilled at every
    step: copy them to keep them.

    dtype (float32 by default), normalize and agent_indicator lay the
    observations out as parallel_env's (Observations): with agent_indicator
    every agent's row has one width."""

    def __init__(self, num_envs, config=None, obs_type="features", max_cycles=0, opponents=None,
                 autoreset="next-step", dtype=np.float32, normalize=False, agent_indicator=False, **overrides):
        self._init_kwargs = dict(num_envs=num_envs, config=config, obs_type=obs_type, max_cycles=max_cycles,
                                 opponents=opponents, autoreset=autoreset, dtype=dtype, normalize=normalize,
                                 agent_indicator=agent_indicator, **overrides)
        if autoreset not in ("next-step", "same-step"):
            raise ValueError(f'autoreset {autoreset!r}: expected "next-step" or "same-step"')
        self.config = load_config(config, **overrides)
        self.possible_agents = agent_names(self.config)
        self.opponents = _opponent_names(opponents, self.possible_agents)
        self.autoreset = autoreset
        self._env = _keepout.VectorEnv(self.config, num_envs, obs_type, max_cycles,
                                       [self.opponents.get(a, "") for a in self.possible_agents] if self.opponents else [],
                                       autoreset == "same-step")
        self.num_envs = self._env.num_envs
        self.num_agents = self._env.num_agents
        self.actions = self.config.actions
        shape = (self.num_envs, self.num_agents)
        roles = [a.split("_")[0] for a in self.possible_agents]
        sizes = [len(_keepout.observation_spec(self.config, obs_type, i)["names"]) for i in range(self.num_agents)]
        self.observations_layout = Observations(self.config, obs_type, roles, sizes, dtype, normalize,
                                                agent_indicator)
        self._raw = np.zeros(shape + (self._env.obs_width,))
        self._obs = self._raw if self.observations_layout.identity else self.observations_layout.buffer(shape[:1])
        self._rewards = np.zeros(shape)
        self._terminated = np.zeros(self.num_envs, dtype=bool)
        self._truncated = np.zeros(self.num_envs, dtype=bool)


    def reset(self, seed=0):
        """every game anew: game e starts as parallel_env().reset(seed=derive_seed(seed, e))"""
        self._env.reset(check_integer(seed, "seed", 0, SEED_MAX), self._raw)
        return self.observations_layout.transform(self._raw, self._obs)

    def step(self, actions):
        """actions (num_envs, agents), integers: action indices in [0, K), or
        -1 to stay (a float or out-of-range array is an error, never cast);
        an opponent's column is not read"""
        a = np.asarray(actions)
        if a.shape != (self.num_envs, self.num_agents):
            raise ValueError(f"actions: shape {a.shape}; expected (num_envs, agents) = {(self.num_envs, self.num_agents)}")
        if a.dtype.kind not in "iu":
            raise TypeError(f"actions: an array of {a.dtype}; expected integers (action indices, -1 to stay)")
        bad = (a < -1) | (a >= self.actions)
        if self.opponents:  # the opponents' columns are not read
            bad[:, [i for i, ag in enumerate(self.possible_agents) if ag in self.opponents]] = False
        if bad.any():
            e, i = (int(k) for k in np.argwhere(bad)[0])
            raise ValueError(f"actions[{e}, {i}]: {int(a[e, i])} is out of range; expected an action index in "
                             f"[0, {self.actions}) or -1 (stay)")
        actions = np.ascontiguousarray(a, dtype=np.int32)
        self._env.step(actions, self._raw, self._rewards, self._terminated, self._truncated)
        return self.observations_layout.transform(self._raw, self._obs), self._rewards, self._terminated, \
            self._truncated

    def close(self):
        pass


def _opponent_names(opponents, agents):
    """{agent: name} from {role: name} or {agent: name}"""
    if opponents is None:
        return {}
    if not isinstance(opponents, dict):
        raise TypeError(f"opponents: a {type(opponents).__name__}; expected a dict {{role or agent: agent name}}")
    out = {}
    for key, name in opponents.items():
        if not isinstance(name, str) or not name:
            raise TypeError(f"opponents[{key!r}]: {_shown(name)}; expected a keepout agent name (random, heuristic, ...)")
        chosen = [a for a in agents if a == key or a.split("_")[0] == key]
        if not chosen:
            raise ValueError(f"opponents: {key!r} is neither a role (attacker, defender) nor an agent "
                             f"({', '.join(agents)})")
        for a in chosen:
            out[a] = name
    if len(out) == len(agents):
        raise ValueError("opponents: every robot is played by an opponent; leave at least one to the caller")
    return out


def vector_env(num_envs, config=None, **kwargs):
    """KeepoutVectorEnv(num_envs, config, obs_type="features", max_cycles=0,
    opponents=None, autoreset="next-step", dtype=numpy.float32,
    normalize=False, agent_indicator=False, **config overrides)"""
    return KeepoutVectorEnv(num_envs, config=config, **kwargs)
