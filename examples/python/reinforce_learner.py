"""A learner of your own in keepout's experiments: REINFORCE with a linear
softmax policy over the seven features, written in plain numpy. keepout plays
it beside its own learners, on the same seeds, protocols and evaluation
(docs/PYTHON.md, "Your own learner in keepout's experiments"):

    keepout experiment examples/python/reinforce.toml --agent reinforce=examples/python/reinforce_learner.py:make

make(info) is the factory: keepout calls it for each robot of each run with
the robot's role, seed, actions and observation bounds, and plays what it
returns through start / step / end (learning) and policy (frozen)."""

import numpy as np


class Reinforce:
    """softmax(W [x / scale, 1]) over the K actions; at each trial's end every
    decision's log-probability gradient times the trial's return (the
    report's +-1 comes with the last step), with a running baseline"""

    def __init__(self, info, learning_rate=0.05):
        self.k = info["actions"]
        self.scale = np.asarray(info["observation_scale"], dtype=np.float64)
        self.w = np.zeros((self.k, self.scale.size + 1))
        self.rng = np.random.default_rng(info["seed"])  # the robot's seed: the run is reproducible
        self.lr = learning_rate
        self.baseline = 0.0
        self.trace = []

    def _probabilities(self, obs):
        x = np.append(np.asarray(obs) / self.scale, 1.0)
        z = self.w @ x
        e = np.exp(z - z.max())
        return x, e / e.sum()

    def _act(self, obs):
        x, p = self._probabilities(obs)
        a = int(self.rng.choice(self.k, p=p))
        self.trace.append((x, p, a))
        return a

    def start(self, obs):
        self.trace = []
        return self._act(obs)

    def step(self, reward, obs):
        return self._act(obs)

    def end(self, reward, obs):
        advantage = reward - self.baseline
        self.baseline += 0.05 * (reward - self.baseline)
        for x, p, a in self.trace:
            g = -p
            g[a] += 1.0
            self.w += self.lr * advantage * np.outer(g, x)

    def policy(self, obs):
        """frozen play: keepout draws the action (sampled or greedy) from these"""
        return self._probabilities(obs)[1]


def make(info):
    return Reinforce(info)
