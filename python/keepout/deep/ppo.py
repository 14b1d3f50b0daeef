"""PPO, the clipped objective with GAE, as CleanRL's ppo.py writes it, on
many keepout games at once (docs/PYTHON.md, "Deep RL").

Where it differs from CleanRL: the budget is trials, not steps, so the
learning rate anneals with the share of the trials played; the rollout is
num_steps decisions of every game (and every robot of the side, one shared
network); the episode's +-1 comes at its last decision, which the rollout
keeps (same-step autoreset)."""

import numpy as np
import torch
from torch import nn

from ._common import mlp, save_policy, settings_of

# CleanRL's defaults (ppo.py), but for the budget and the rollout's length
DEFAULTS = {
    "learning_rate": 2.5e-4,
    "anneal_lr": True,
    "num_steps": 128,       # decisions of every game per rollout
    "gamma": 0.99,          # per decision
    "gae_lambda": 0.95,
    "num_minibatches": 4,
    "update_epochs": 4,
    "norm_adv": True,
    "clip_coef": 0.2,
    "clip_vloss": True,
    "ent_coef": 0.01,
    "vf_coef": 0.5,
    "max_grad_norm": 0.5,
    "hidden": (64, 64),
}
RANGES = {"learning_rate": (0, 1), "num_steps": (1, 100000), "gamma": (0, 1), "gae_lambda": (0, 1),
          "num_minibatches": (1, 100000), "update_epochs": (1, 1000), "clip_coef": (0, 10), "ent_coef": (0, 10),
          "vf_coef": (0, 100), "max_grad_norm": (0, 1e6)}


class PPO:
    """The learner of one side: act(x) on a batch of scaled observations
    (n, inputs) gives n actions; observe(rewards, dones, next_x, frac) records
    the step and updates after num_steps of them. frac is the share of the
    budget played (for the learning rate's annealing)."""

    algorithm = "ppo"

    def __init__(self, inputs, actions, n, trials, settings, rng):
        self.settings = settings_of("ppo", DEFAULTS, RANGES, settings)
        s = self.settings
        self.rng = rng
        hidden = tuple(s["hidden"])
        self.actor = mlp(inputs, hidden, actions, "tanh", last_std=0.01)
        self.critic = mlp(inputs, hidden, 1, "tanh", last_std=1.0)
        self.optimizer = torch.optim.Adam(list(self.actor.parameters()) + list(self.critic.parameters()),
                                          lr=s["learning_rate"], eps=1e-5)
        T = s["num_steps"]
        if s["num_minibatches"] > T * n:
            raise ValueError(f"ppo: num_minibatches {s['num_minibatches']} is more than a rollout's {T * n} samples "
                             f"(num_steps {T} x {n} robots' games)")
        self.T, self.n = T, n
        self.obs = torch.zeros((T, n, inputs))
        self.actions = torch.zeros((T, n), dtype=torch.long)
        self.logprobs = torch.zeros((T, n))
        self.rewards = torch.zeros((T, n))
        self.dones = torch.zeros((T, n))
        self.values = torch.zeros((T, n))
        self.next_done = torch.zeros(n)
        self.step = 0

    def act(self, x):
        with torch.no_grad():
            logits = self.actor(x)
            value = self.critic(x).flatten()
        dist = torch.distributions.Categorical(logits=logits)
        a = dist.sample()
        t = self.step
        self.obs[t] = x
        self.dones[t] = self.next_done
        self.values[t] = value
        self.actions[t] = a
        self.logprobs[t] = dist.log_prob(a)
        return a.numpy().astype(np.int32)

    def observe(self, rewards, dones, next_x, frac):
        self.rewards[self.step] = torch.as_tensor(rewards, dtype=torch.float32)
        self.next_done = torch.as_tensor(dones, dtype=torch.float32)
        self.step += 1
        if self.step == self.T:
            self.update(next_x, frac)
            self.step = 0

    def update(self, next_x, frac):
        s = self.settings
        if s["anneal_lr"]:
            self.optimizer.param_groups[0]["lr"] = (1.0 - frac) * s["learning_rate"]
        gamma, lam = s["gamma"], s["gae_lambda"]
        with torch.no_grad():
            next_value = self.critic(next_x).flatten()
            advantages = torch.zeros_like(self.rewards)
            last = 0
            for t in reversed(range(self.T)):
                if t == self.T - 1:
                    nonterminal, next_values = 1.0 - self.next_done, next_value
                else:
                    nonterminal, next_values = 1.0 - self.dones[t + 1], self.values[t + 1]
                delta = self.rewards[t] + gamma * next_values * nonterminal - self.values[t]
                advantages[t] = last = delta + gamma * lam * nonterminal * last
            returns = advantages + self.values
        b_obs = self.obs.reshape(-1, self.obs.shape[-1])
        b_actions = self.actions.reshape(-1)
        b_logprobs = self.logprobs.reshape(-1)
        b_adv = advantages.reshape(-1)
        b_returns = returns.reshape(-1)
        b_values = self.values.reshape(-1)
        batch = b_obs.shape[0]
        minibatch = batch // int(s["num_minibatches"])
        for _ in range(int(s["update_epochs"])):
            order = self.rng.permutation(batch)
            for start in range(0, batch - minibatch + 1, minibatch):
                mb = torch.as_tensor(order[start:start + minibatch])
                logits = self.actor(b_obs[mb])
                dist = torch.distributions.Categorical(logits=logits)
                newlogprob = dist.log_prob(b_actions[mb])
                entropy = dist.entropy()
                ratio = (newlogprob - b_logprobs[mb]).exp()
                adv = b_adv[mb]
                if s["norm_adv"]:
                    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                pg_loss = torch.max(-adv * ratio, -adv * torch.clamp(ratio, 1 - s["clip_coef"], 1 + s["clip_coef"])).mean()
                newvalue = self.critic(b_obs[mb]).flatten()
                if s["clip_vloss"]:
                    unclipped = (newvalue - b_returns[mb]) ** 2
                    clipped = b_values[mb] + torch.clamp(newvalue - b_values[mb], -s["clip_coef"], s["clip_coef"])
                    v_loss = 0.5 * torch.max(unclipped, (clipped - b_returns[mb]) ** 2).mean()
                else:
                    v_loss = 0.5 * ((newvalue - b_returns[mb]) ** 2).mean()
                loss = pg_loss - s["ent_coef"] * entropy.mean() + s["vf_coef"] * v_loss
                self.optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(list(self.actor.parameters()) + list(self.critic.parameters()),
                                         s["max_grad_norm"])
                self.optimizer.step()

    def save(self, config, role, side, trials, path):
        """the actor as a keepout checkpoint: sampled, it draws from the softmax of its logits"""
        save_policy(config, role, "ppo", "logits", 0.0, side, self.actor, trials, path)
