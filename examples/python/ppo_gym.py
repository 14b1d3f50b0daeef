"""PPO, written as a stock single-file client would write it (the shape of
CleanRL's ppo.py), training keepout's attacker against gym_vector_env's random
defender; then the policy is evaluated frozen, sampled and greedy, on the same
trials for every seed. Prints one line per rollout block and the result.

    PYTHONPATH=build/release/python /usr/bin/python3 examples/python/ppo_gym.py --trials 20000 --seed 1 \
        --save ppo.ckpt
    build/release/keepout play --attacker ckpt:ppo.ckpt --defender random --trials 2000

Only what a Gymnasium vector environment offers is used (reset(seed=),
step -> 5-tuple, single_observation_space, single_action_space), with the
environment's options that make a network's input sensible: float32
observations in [-1, 1] (normalize=True) and the ending step's observation
already the next trial's start (autoreset="same-step"), as this loop expects.
The budget is counted in trials, so that it compares with keepout train's.
"""

import argparse
import json
import time

import numpy as np
import torch
import torch.nn as nn
from torch.distributions.categorical import Categorical

import keepout


def layer(n_in, n_out, std=np.sqrt(2), bias=0.0):
    lin = nn.Linear(n_in, n_out)
    nn.init.orthogonal_(lin.weight, std)
    nn.init.constant_(lin.bias, bias)
    return lin


class ActorCritic(nn.Module):
    def __init__(self, n_obs, n_actions, hidden=64):
        super().__init__()
        self.critic = nn.Sequential(layer(n_obs, hidden), nn.Tanh(), layer(hidden, hidden), nn.Tanh(),
                                    layer(hidden, 1, std=1.0))
        self.actor = nn.Sequential(layer(n_obs, hidden), nn.Tanh(), layer(hidden, hidden), nn.Tanh(),
                                   layer(hidden, n_actions, std=0.01))

    def value(self, x):
        return self.critic(x)

    def act(self, x, action=None):
        dist = Categorical(logits=self.actor(x))
        if action is None:
            action = dist.sample()
        return action, dist.log_prob(action), dist.entropy(), self.critic(x)


def make_env(args):
    return keepout.gym_vector_env(args.num_envs, role="attacker", opponent=args.opponent, config=args.config,
                                  normalize=True, autoreset="same-step")


def evaluate(net, args, greedy):
    """the attacker's win fraction over args.eval trials, frozen: each game plays its share of them to the end
    (counting the first trials to end would favour short ones)"""
    envs = make_env(args)
    obs, _ = envs.reset(seed=args.eval_seed)
    quota = np.full(args.num_envs, args.eval // args.num_envs)
    quota[:args.eval % args.num_envs] += 1
    wins = 0
    with torch.no_grad():
        while quota.any():
            logits = net.actor(torch.as_tensor(obs))
            a = logits.argmax(1) if greedy else Categorical(logits=logits).sample()
            obs, reward, term, trunc, _ = envs.step(a.numpy())
            counted = (term | trunc) & (quota > 0)
            wins += int((reward[counted] > 0).sum())
            quota -= counted
    return wins / args.eval


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=20000, help="training budget in trials")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--config", default=None, help="a keepout config (TOML); the default game without")
    p.add_argument("--opponent", default="random", help="the defender: a keepout agent name")
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--num-steps", type=int, default=128)
    p.add_argument("--learning-rate", type=float, default=2.5e-4)
    p.add_argument("--gamma", type=float, default=0.99)
    p.add_argument("--gae-lambda", type=float, default=0.95)
    p.add_argument("--num-minibatches", type=int, default=4)
    p.add_argument("--update-epochs", type=int, default=4)
    p.add_argument("--clip-coef", type=float, default=0.2)
    p.add_argument("--ent-coef", type=float, default=0.01)
    p.add_argument("--vf-coef", type=float, default=0.5)
    p.add_argument("--max-grad-norm", type=float, default=0.5)
    p.add_argument("--eval", type=int, default=2000, help="trials of the frozen evaluation")
    p.add_argument("--eval-seed", type=int, default=1000)
    p.add_argument("--save", default=None, help="write the policy as a keepout checkpoint here (keepout play plays it)")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    args = p.parse_args()

    torch.manual_seed(args.seed)
    torch.set_num_threads(1)
    envs = make_env(args)
    n_obs = envs.single_observation_space.shape[0]
    n_act = int(envs.single_action_space.n)
    net = ActorCritic(n_obs, n_act)
    opt = torch.optim.Adam(net.parameters(), lr=args.learning_rate, eps=1e-5)

    T, N = args.num_steps, args.num_envs
    obs = torch.zeros((T, N, n_obs))
    actions = torch.zeros((T, N), dtype=torch.long)
    logprobs, rewards, dones, values = (torch.zeros((T, N)) for _ in range(4))
    batch = T * N
    minibatch = batch // args.num_minibatches

    next_obs = torch.as_tensor(envs.reset(seed=args.seed)[0].copy())
    next_done = torch.zeros(N)
    trials = wins = 0
    start = time.perf_counter()
    while trials < args.trials:
        opt.param_groups[0]["lr"] = args.learning_rate * (1.0 - trials / args.trials)
        block_trials = block_wins = 0
        for t in range(T):
            obs[t], dones[t] = next_obs, next_done
            with torch.no_grad():
                action, logprob, _, value = net.act(next_obs)
            values[t] = value.flatten()
            actions[t], logprobs[t] = action, logprob
            o, r, term, trunc, _ = envs.step(action.numpy())
            done = term | trunc
            rewards[t] = torch.as_tensor(r.copy(), dtype=torch.float32)  # the ending step carries the +-1: kept
            next_obs, next_done = torch.as_tensor(o.copy()), torch.as_tensor(done, dtype=torch.float32)
            block_trials += int(done.sum())
            block_wins += int((r[done] > 0).sum())
        trials += block_trials
        wins += block_wins

        with torch.no_grad():  # generalised advantage estimation, bootstrapped where the trial goes on
            next_value = net.value(next_obs).flatten()
            adv = torch.zeros_like(rewards)
            last = torch.zeros(N)
            for t in reversed(range(T)):
                nonterminal = 1.0 - (next_done if t == T - 1 else dones[t + 1])
                following = next_value if t == T - 1 else values[t + 1]
                delta = rewards[t] + args.gamma * following * nonterminal - values[t]
                last = delta + args.gamma * args.gae_lambda * nonterminal * last
                adv[t] = last
            returns = adv + values

        b_obs, b_act, b_logp = obs.reshape(batch, n_obs), actions.reshape(batch), logprobs.reshape(batch)
        b_adv, b_ret, b_val = adv.reshape(batch), returns.reshape(batch), values.reshape(batch)
        for _ in range(args.update_epochs):
            order = torch.randperm(batch)
            for k in range(0, batch, minibatch):
                mb = order[k:k + minibatch]
                _, logp, entropy, v = net.act(b_obs[mb], b_act[mb])
                ratio = (logp - b_logp[mb]).exp()
                a = b_adv[mb]
                a = (a - a.mean()) / (a.std() + 1e-8)
                pg_loss = torch.max(-a * ratio, -a * ratio.clamp(1 - args.clip_coef, 1 + args.clip_coef)).mean()
                v = v.flatten()
                v_clipped = b_val[mb] + (v - b_val[mb]).clamp(-args.clip_coef, args.clip_coef)
                v_loss = 0.5 * torch.max((v - b_ret[mb]) ** 2, (v_clipped - b_ret[mb]) ** 2).mean()
                loss = pg_loss - args.ent_coef * entropy.mean() + args.vf_coef * v_loss
                opt.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(net.parameters(), args.max_grad_norm)
                opt.step()
        if not args.json:
            print(f"trials {trials:6d}  training wins {block_wins / max(block_trials, 1):.3f}  "
                  f"{time.perf_counter() - start:6.1f} s", flush=True)

    seconds = time.perf_counter() - start
    if args.save:  # the actor, on the normalised features, as keepout's C++ forward pass plays it
        from keepout import deep

        deep.save_checkpoint(net.actor, args.save, config=args.config, role="attacker", trials=trials)
    result = {"trials": trials, "seed": args.seed, "seconds": round(seconds, 1), "eval_trials": args.eval,
              "sample": evaluate(net, args, greedy=False), "greedy": evaluate(net, args, greedy=True)}
    if args.json:
        print(json.dumps(result))
    else:
        print(f"after {trials} trials ({seconds:.0f} s): frozen attacker wins {result['sample']:.3f} sampled, "
              f"{result['greedy']:.3f} greedy, over {args.eval} trials (seed {args.eval_seed})")


if __name__ == "__main__":
    main()
