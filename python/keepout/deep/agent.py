"""PPO and DQN as learners of keepout's experiments (keepout.experiment):
one robot's learner, a decision at a time, on the same terms as every
learner (docs/PYTHON.md, "Your own learner in keepout's experiments").

    keepout.experiment.run("configs/table1.toml", agents={"dqn": keepout.deep.dqn_agent}, ...)
    keepout experiment configs/table1.toml --agent dqn=keepout.deep:dqn_agent ...

The algorithm and its settings are keepout.deep's (ppo.DEFAULTS,
dqn.DEFAULTS), the network's input the feature observation divided by its
scale, the budget the run's learning trials (info["trials"]). Seeded by the
robot's seed: its network, its draws and its torch generator are its own
(each call runs on its own torch generator state, one call at a time), so a
run gives the same results whatever runs beside it. Frozen, keepout plays it by policy(obs): PPO
the softmax of its logits, DQN epsilon-greedy at end_e (as their checkpoints
play sampled); greedy, the most probable action."""

import threading

import numpy as np
import torch

from . import dqn, ppo
from ._common import settings_of
from .dqn import DQN
from .ppo import PPO

ALGORITHMS = {"ppo": PPO, "dqn": DQN}
# torch's generator is one for the process and its operations release the GIL:
# each agent's call swaps its own generator state in under this lock
_TORCH = threading.Lock()


class DeepAgent:
    """one robot's PPO or DQN learner behind start / step / end / policy"""

    def __init__(self, algorithm, info, settings=None):
        if algorithm not in ALGORITHMS:
            raise ValueError(f"algorithm {algorithm!r}: expected one of {', '.join(ALGORITHMS)}")
        self.algorithm = algorithm
        self.scale = np.asarray(info["observation_scale"], dtype=np.float64)
        self.actions = int(info["actions"])
        self.trials = max(int(info["trials"]), 1)
        self.done = 0
        seed = int(info["seed"])
        with _TORCH, torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed % (2 ** 63))
            self.learner = ALGORITHMS[algorithm](len(self.scale), self.actions, 1, self.trials, dict(settings or {}),
                                                 np.random.default_rng(seed))
            self._state = torch.get_rng_state()

    def _x(self, obs):
        return torch.as_tensor((np.asarray(obs, dtype=np.float64) / self.scale)[None, :], dtype=torch.float32)

    def _run(self, f):
        with _TORCH, torch.random.fork_rng(devices=[]):
            torch.set_rng_state(self._state)
            out = f()
            self._state = torch.get_rng_state()
        return out

    def start(self, obs):
        return self._run(lambda: int(self.learner.act(self._x(obs))[0]))

    def step(self, reward, obs):
        def f():
            x = self._x(obs)
            self.learner.observe(np.array([reward]), np.array([False]), x, min(1.0, self.done / self.trials))
            return int(self.learner.act(x)[0])
        return self._run(f)

    def end(self, reward, obs):
        self.done += 1
        self._run(lambda: self.learner.observe(np.array([reward]), np.array([True]), self._x(obs),
                                               min(1.0, self.done / self.trials)))

    def policy(self, obs):
        with _TORCH, torch.no_grad():
            x = self._x(obs)
            if self.algorithm == "ppo":
                return torch.softmax(self.learner.actor(x)[0].double(), 0).numpy()
            p = np.full(self.actions, self.learner.settings["end_e"] / self.actions)
            p[int(self.learner.q(x)[0].argmax())] += 1.0 - self.learner.settings["end_e"]
            return p


def agent(algorithm, **settings):
    """a factory of algorithm ("ppo" or "dqn") learners with these settings over its DEFAULTS"""
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm {algorithm!r}: expected one of {', '.join(ALGORITHMS)}")
    module = {"ppo": ppo, "dqn": dqn}[algorithm]
    settings_of(algorithm, module.DEFAULTS, module.RANGES, settings)  # a bad setting fails here, before any run

    def factory(info):
        return DeepAgent(algorithm, info, settings)
    factory.__name__ = f"{algorithm}_agent"
    return factory


ppo_agent = agent("ppo")
dqn_agent = agent("dqn")
