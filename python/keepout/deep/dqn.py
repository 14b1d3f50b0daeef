"""DQN with a replay buffer, a target network, a linear epsilon schedule and
the double-Q target, as CleanRL's dqn.py writes it (but double-Q, which
CleanRL's dqn.py is not), on many keepout games at once (docs/PYTHON.md,
"Deep RL").

Where it differs from CleanRL: the budget is trials, not steps, so epsilon
falls with the share of the trials played; every game's (and every robot's)
transition goes into the one buffer; the target is double-Q (the online
network picks the next action, the target network values it)."""

import numpy as np
import torch
import torch.nn.functional as F

from ._common import mlp, save_policy, settings_of

# CleanRL's defaults (dqn.py), scaled to keepout's budgets where they are in steps
DEFAULTS = {
    "learning_rate": 2.5e-4,
    "buffer_size": 50000,          # transitions
    "gamma": 0.99,                 # per decision
    "tau": 1.0,                    # target network: tau online + (1 - tau) target
    "target_network_frequency": 500,  # updates between target syncs
    "batch_size": 128,
    "start_e": 1.0,
    "end_e": 0.05,
    "exploration_fraction": 0.5,   # of the trials, over which epsilon falls to end_e
    "learning_starts": 5000,       # transitions before the first update
    "train_frequency": 10,         # transitions per update (counting every game's)
    "hidden": (120, 84),
}
RANGES = {"learning_rate": (0, 1), "buffer_size": (1, 10 ** 8), "gamma": (0, 1), "tau": (0, 1),
          "target_network_frequency": (1, 10 ** 9), "batch_size": (1, 10 ** 6), "start_e": (0, 1), "end_e": (0, 1),
          "exploration_fraction": (0, 1), "learning_starts": (0, 10 ** 9), "train_frequency": (1, 10 ** 9)}


class DQN:
    """The learner of one side (the interface of PPO: act, observe, save)."""

    algorithm = "dqn"

    def __init__(self, inputs, actions, n, trials, settings, rng):
        self.settings = settings_of("dqn", DEFAULTS, RANGES, settings)
        s = self.settings
        self.rng = rng
        self.actions_n = actions
        self.q = mlp(inputs, tuple(s["hidden"]), actions, "relu")
        self.target = mlp(inputs, tuple(s["hidden"]), actions, "relu")
        self.target.load_state_dict(self.q.state_dict())
        self.optimizer = torch.optim.Adam(self.q.parameters(), lr=s["learning_rate"])
        cap = int(s["buffer_size"])
        self.cap, self.size, self.head = cap, 0, 0
        self.b_obs = torch.zeros((cap, inputs))
        self.b_next = torch.zeros((cap, inputs))
        self.b_act = torch.zeros(cap, dtype=torch.long)
        self.b_rew = torch.zeros(cap)
        self.b_done = torch.zeros(cap)
        self.n = n
        self.epsilon = s["start_e"]
        self.seen = 0       # transitions
        self.updates = 0
        self.since_update = 0
        self._x = None
        self._a = None

    def act(self, x):
        with torch.no_grad():
            greedy = self.q(x).argmax(dim=1).numpy()
        explore = self.rng.random(self.n) < self.epsilon
        a = np.where(explore, self.rng.integers(0, self.actions_n, self.n), greedy).astype(np.int32)
        self._x, self._a = x, a
        return a

    def observe(self, rewards, dones, next_x, frac):
        s = self.settings
        idx = (self.head + np.arange(self.n)) % self.cap
        t = torch.as_tensor(idx)
        self.b_obs[t] = self._x
        self.b_next[t] = next_x
        self.b_act[t] = torch.as_tensor(self._a, dtype=torch.long)
        self.b_rew[t] = torch.as_tensor(rewards, dtype=torch.float32)
        self.b_done[t] = torch.as_tensor(dones, dtype=torch.float32)
        self.head = (self.head + self.n) % self.cap
        self.size = min(self.size + self.n, self.cap)
        self.seen += self.n
        self.since_update += self.n
        slope = (s["start_e"] - s["end_e"]) / max(s["exploration_fraction"], 1e-9)
        self.epsilon = max(s["end_e"], s["start_e"] - slope * frac)
        if self.seen < s["learning_starts"]:
            return
        while self.since_update >= s["train_frequency"]:
            self.since_update -= s["train_frequency"]
            self.update()

    def update(self):
        s = self.settings
        mb = torch.as_tensor(self.rng.integers(0, self.size, int(s["batch_size"])))
        with torch.no_grad():
            best = self.q(self.b_next[mb]).argmax(dim=1, keepdim=True)          # double-Q: online picks
            next_q = self.target(self.b_next[mb]).gather(1, best).squeeze(1)     # the target values
            target = self.b_rew[mb] + s["gamma"] * next_q * (1.0 - self.b_done[mb])
        q = self.q(self.b_obs[mb]).gather(1, self.b_act[mb].unsqueeze(1)).squeeze(1)
        loss = F.mse_loss(q, target)
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        self.updates += 1
        if self.updates % int(s["target_network_frequency"]) == 0:
            tau = s["tau"]
            for tp, qp in zip(self.target.parameters(), self.q.parameters()):
                tp.data.copy_(tau * qp.data + (1.0 - tau) * tp.data)

    def save(self, config, role, side, trials, path):
        """the Q network as a keepout checkpoint: sampled, epsilon-greedy at end_e; greedy, its argmax"""
        save_policy(config, role, "dqn", "q-values", self.settings["end_e"], side, self.q, trials, path)
