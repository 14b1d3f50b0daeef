"""What PPO and DQN share: the networks, the observation's scale, the
checkpoint they are saved as, and the training loop over keepout.vector_env
(docs/PYTHON.md, "Deep RL")."""

import json
import math
import os
import secrets
import time

import numpy as np
import torch
from torch import nn

from .. import _keepout
from .._config import SEED_MAX, check_integer, load_config
from .._env import observation_scale, vector_env

ROLES = ("attacker", "defender")


def mlp(inputs, hidden, outputs, activation, last_std=1.0, hidden_std=math.sqrt(2)):
    """an nn.Sequential of Linear layers with `activation` ("tanh" or "relu")
    between them, initialised as CleanRL does: orthogonal weights (gain
    sqrt 2, the last layer last_std), zero biases"""
    act = {"tanh": nn.Tanh, "relu": nn.ReLU}[activation]
    layers, width = [], inputs
    for h in hidden:
        layer = nn.Linear(width, h)
        nn.init.orthogonal_(layer.weight, hidden_std)
        nn.init.constant_(layer.bias, 0.0)
        layers += [layer, act()]
        width = h
    last = nn.Linear(width, outputs)
    nn.init.orthogonal_(last.weight, last_std)
    nn.init.constant_(last.bias, 0.0)
    layers.append(last)
    return nn.Sequential(*layers)


def layers_of(net):
    """the network as the checkpoint stores it: (weight, bias, activation) per Linear"""
    out = []
    modules = list(net)
    for i, m in enumerate(modules):
        if isinstance(m, nn.Linear):
            nxt = modules[i + 1] if i + 1 < len(modules) else None
            act = "tanh" if isinstance(nxt, nn.Tanh) else "relu" if isinstance(nxt, nn.ReLU) else "none"
            out.append((m.weight.detach().double().numpy(), m.bias.detach().double().numpy(), act))
    return out


def atomic_write(path, text):
    """write text to path through a temporary file in its directory, then
    rename; created with mode 0666 less the umask, as keepout's own files and
    checkpoints are (mkstemp's 0600 is not the user's choice)"""
    d = os.path.dirname(os.path.abspath(path))
    while True:
        tmp = os.path.join(d, f".tmp-{os.path.basename(path)}-{os.getpid()}-{secrets.token_hex(4)}")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            break
        except FileExistsError:
            continue
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def settings_of(algorithm, defaults, ranges, settings):
    """defaults updated by settings, each checked against its range [lo, hi]
    (a ValueError naming the setting, its value and the range)"""
    unknown = set(settings) - set(defaults)
    if unknown:
        raise ValueError(f"{algorithm}: unknown setting {sorted(unknown)[0]!r}; the settings are {', '.join(defaults)}")
    out = {**defaults, **settings}
    for name, (lo, hi) in ranges.items():
        v = out[name]
        if isinstance(defaults[name], int) and not isinstance(defaults[name], bool):
            ok = isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi
            what = "an integer"
        else:
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and lo <= v <= hi
            what = "a number"
        if not ok:
            raise ValueError(f"{algorithm}: {name} {v!r}; expected {what} in [{lo:g}, {hi:g}]")
    hidden = out["hidden"]
    if not isinstance(hidden, (tuple, list)) or not hidden or \
            any(not isinstance(w, int) or isinstance(w, bool) or not 1 <= w <= 4096 for w in hidden):
        raise ValueError(f"{algorithm}: hidden {hidden!r}; expected layer widths, e.g. (64, 64), 1 to 4096 each")
    out["hidden"] = tuple(hidden)
    return out


class Side:
    """one role's learner: which robots it plays (columns of the vector env),
    the width of its observation and the scale of each input"""

    def __init__(self, config, role, robots, width):
        self.role = role
        self.robots = robots
        self.width = width
        self.scale = observation_scale(config, width)

    def inputs(self, obs):
        """the network's input for obs (num_envs, robots, width): one row a robot, scaled, float32"""
        x = obs[:, self.robots, :self.width].reshape(-1, self.width) / self.scale
        return torch.as_tensor(x, dtype=torch.float32)


def save_policy(config, role, algorithm, output, epsilon, side, net, trials, path):
    """net as a keepout checkpoint (kind mlp) at path, written atomically"""
    _keepout.save_mlp_checkpoint(os.fspath(path), config, role, algorithm, output, float(epsilon),
                                 [0.0] * side.width, [float(v) for v in side.scale], layers_of(net), int(trials))


def save_checkpoint(net, path, config=None, role="attacker", output="logits", epsilon=0.0, trials=0,
                    algorithm="ppo"):
    """a torch network trained on normalize=True feature observations
    (parallel_env, vector_env, gym_env or gym_vector_env with normalize=True,
    obs_type="features", no agent_indicator) saved as a keepout checkpoint
    that `keepout play --attacker ckpt:PATH` and every other command play:
    net an nn.Sequential of Linear layers with Tanh or ReLU between them,
    its outputs the actions' logits (output="logits", played by
    evaluation.policy: sampled or greedy) or Q-values ("q-values", played
    epsilon-greedy when sampled). Written atomically; a network of another
    shape than the game's observation and actions is a ValueError."""
    cfg = load_config(config)
    if role not in ROLES:
        raise ValueError(f"role {role!r}: expected \"attacker\" or \"defender\"")
    if not isinstance(net, nn.Sequential):
        raise TypeError(f"net: a {type(net).__name__}; expected a torch.nn.Sequential of Linear, Tanh and ReLU")
    for m in net:
        if not isinstance(m, (nn.Linear, nn.Tanh, nn.ReLU)):
            raise ValueError(f"net: a {type(m).__name__} layer; expected only Linear, Tanh and ReLU")
    layers = layers_of(net)
    if not layers:
        raise ValueError("net: no Linear layer")
    width = layers[0][0].shape[1]
    team = cfg.attackers if role == "attacker" else cfg.defenders
    expected = 7 + (4 if team > 1 else 0)
    if width != expected:
        raise ValueError(f"net: {width} inputs; a {role}'s feature observation has {expected} here (normalize=True, "
                         "without agent_indicator)")
    _keepout.save_mlp_checkpoint(os.fspath(path), cfg, role, algorithm, output, float(epsilon), [0.0] * width,
                                 [float(v) for v in observation_scale(cfg, width)], layers, int(trials))


def evaluate(config, attacker, defender, trials, seed, policy):
    """the attacker's win fraction in `trials` frozen trials, acting by policy
    (keepout.evaluate: the one frozen evaluation)"""
    from .._learn import evaluate as frozen

    return frozen(config, attacker, defender, trials, seed, policy)["attacker_win_fraction"]


# curve.csv's columns: keepout train --save's (keepout plot draws either), then the agent-steps
CURVE_COLUMNS = ["block", "trials", "block_trials", "attacker_wins", "attacker_win_fraction", "ci95_lo", "ci95_hi",
                 "seconds"]


def curve_csv(curve):
    """the curve as curve.csv: one row a point"""
    evaluated = bool(curve) and "sample_attacker_wins" in curve[0]
    head = CURVE_COLUMNS + (["frozen_sample", "frozen_greedy"] if evaluated else []) + ["agent_steps"]
    rows = []
    for i, p in enumerate(curve, 1):
        lo, hi = _keepout.wilson(p["block_wins"], p["block_trials"]) if p["block_trials"] else (0.0, 1.0)
        v = [i, p["trials"], p["block_trials"], p["block_wins"], p["train_attacker_wins"], lo, hi, p["seconds"]]
        if evaluated:
            v += [p["sample_attacker_wins"], p["greedy_attacker_wins"]]
        rows.append(",".join(f"{x:.6g}" if isinstance(x, float) else str(x) for x in v + [p["agent_steps"]]))
    return ",".join(head) + "\n" + "".join(r + "\n" for r in rows)


def train(algorithms, config=None, attacker="ppo", defender="random", trials=20000, seed=1, num_envs=16,
          block=1000, eval_trials=0, save=None, settings=None, progress=None, threads=1, tensorboard=None):
    """Trains the sides named by an algorithm ("ppo", "dqn") against the
    others (keepout agents, frozen) or each other (self-play: independent
    learners) for `trials` trials of num_envs games at once. Returns the
    summary: the learning curve (one point a block: training wins, and with
    eval_trials > 0 frozen evaluations sampled and greedy), the speed, where
    the time went. settings: {algorithm: {setting: value}} over its
    DEFAULTS (ppo.DEFAULTS, dqn.DEFAULTS). With save, writes save/attacker.ckpt or defender.ckpt,
    save/curve.csv (rewritten at every point, so an interrupted run keeps
    its points) and save/summary.json. tensorboard: a folder where
    torch.utils.tensorboard's SummaryWriter logs the curve's scalars too.
    Same seed, same result on one machine."""
    trials = check_integer(trials, "trials", 1, 10 ** 9)
    seed = check_integer(seed, "seed", 0, SEED_MAX)
    num_envs = check_integer(num_envs, "num_envs", 1, 4096)
    block = check_integer(block, "block", 1, 10 ** 9)
    eval_trials = check_integer(eval_trials, "eval_trials", 0, 10 ** 9)
    cfg = load_config(config)
    names = {"attacker": attacker, "defender": defender}
    learning = [r for r in ROLES if names[r] in algorithms]
    if not learning:
        raise ValueError(f"nothing to learn: neither side names an algorithm ({', '.join(sorted(algorithms))}); "
                         f"the attacker is {attacker!r}, the defender {defender!r}")
    opponents = {r: names[r] for r in ROLES if r not in learning}
    settings = dict(settings or {})
    for name in settings:
        if name not in algorithms:
            raise ValueError(f"settings: {name!r} is not an algorithm ({', '.join(sorted(algorithms))}); "
                             f"expected {{algorithm: {{setting: value}}}}")
    if save is not None:  # a folder that cannot be made fails now, not after the training
        os.makedirs(save, exist_ok=True)
    writer = _summary_writer(tensorboard)
    torch.manual_seed(seed)
    torch.set_num_threads(threads)
    # float64, unscaled: Side.inputs scales by the scale the checkpoint keeps
    venv = vector_env(num_envs, cfg, opponents=opponents or None, autoreset="same-step", dtype=np.float64)
    agents = venv.possible_agents
    sides, learners = {}, {}
    for k, role in enumerate(learning):
        robots = [i for i, a in enumerate(agents) if a.startswith(role)]
        width = 7 + (4 if len(robots) > 1 else 0)
        side = Side(cfg, role, robots, width)
        sides[role] = side
        algo = algorithms[names[role]]
        learners[role] = algo(width, cfg.actions, num_envs * len(robots), trials, dict(settings.get(names[role], {})),
                              np.random.default_rng(_keepout.derive_seed(seed, 10 + k)))
    obs = venv.reset(seed).copy()
    actions = np.full((num_envs, len(agents)), -1, dtype=np.int32)
    done_trials, block_trials, block_wins = 0, 0, 0
    curve, steps = [], 0
    env_seconds = eval_seconds = 0.0  # the curve's seconds are training's: its evaluations left out
    start = time.perf_counter()
    next_point = block
    while done_trials < trials:
        for role, learner in learners.items():
            side = sides[role]
            actions[:, side.robots] = learner.act(side.inputs(obs)).reshape(num_envs, len(side.robots))
        t0 = time.perf_counter()
        next_obs, rewards, terminated, truncated = venv.step(actions)
        env_seconds += time.perf_counter() - t0
        obs = next_obs.copy()
        done = terminated | truncated
        frac = min(1.0, done_trials / trials)
        for role, learner in learners.items():
            side = sides[role]
            n = len(side.robots)
            learner.observe(rewards[:, side.robots].reshape(-1), np.repeat(done, n), side.inputs(obs), frac)
        steps += num_envs * len(learning)
        ended = int(done.sum())
        if ended:
            done_trials += ended
            block_trials += ended
            block_wins += int((rewards[done, 0] > 0).sum())
        while done_trials >= next_point or (done_trials >= trials and block_trials):
            if done_trials >= next_point:  # a step that ends several blocks' worth makes one point, at the last
                next_point = done_trials // block * block
            point = {"trials": min(done_trials, next_point), "seconds": time.perf_counter() - start - eval_seconds,
                     "agent_steps": steps, "train_attacker_wins": block_wins / max(block_trials, 1),
                     "block_trials": block_trials, "block_wins": block_wins}
            if eval_trials and save is not None:
                t0 = time.perf_counter()
                for policy in ("sample", "greedy"):
                    point[f"{policy}_attacker_wins"] = _evaluate_now(cfg, learners, sides, names, save, point["trials"],
                                                                     eval_trials, seed, policy)
                eval_seconds += time.perf_counter() - t0
            curve.append(point)
            if save is not None:
                atomic_write(os.path.join(save, "curve.csv"), curve_csv(curve))
            if writer is not None:
                for key, value in point.items():
                    if key != "trials":
                        writer.add_scalar(f"keepout/{key}", value, point["trials"])
                writer.flush()
            if progress:
                progress(point, trials)
            block_trials = block_wins = 0
            next_point += block
            if done_trials >= trials:
                break
    seconds = time.perf_counter() - start - eval_seconds
    if writer is not None:
        writer.close()
    summary = {
        "algorithms": {r: names[r] for r in learning}, "attacker": attacker, "defender": defender,
        "trials": done_trials, "seed": seed, "num_envs": num_envs, "threads": threads,
        "settings": {r: learners[r].settings for r in learning},
        "agent_steps": steps, "seconds": seconds, "agent_steps_per_s": steps / seconds if seconds else 0.0,
        "env_share": env_seconds / seconds if seconds else 0.0, "curve": curve,
    }
    if save is not None:
        os.makedirs(save, exist_ok=True)
        for role in learning:
            learners[role].save(cfg, role, sides[role], done_trials, os.path.join(save, f"{role}.ckpt"))
        atomic_write(os.path.join(save, "curve.csv"), curve_csv(curve))
        atomic_write(os.path.join(save, "summary.json"), json.dumps(summary, indent=1) + "\n")
    return summary


def _summary_writer(folder):
    """torch.utils.tensorboard's SummaryWriter logging into folder (None: none)"""
    if folder is None:
        return None
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError as e:
        raise ValueError(f"--tensorboard {folder}: PyTorch's SummaryWriter cannot be imported ({e}); it needs the "
                         "tensorboard package, which Debian does not ship: install it into a venv with "
                         "--system-site-packages, or leave --tensorboard out (curve.csv holds the same scalars)") \
            from None
    return SummaryWriter(os.fspath(folder))


def _evaluate_now(cfg, learners, sides, names, save, trials_so_far, eval_trials, seed, policy):
    """the learners as they are now, saved and played frozen (keepout's own match, as every learner is evaluated)"""
    os.makedirs(save, exist_ok=True)
    played = dict(names)
    for role, learner in learners.items():
        path = os.path.join(save, f".eval-{role}.ckpt")
        learner.save(cfg, role, sides[role], trials_so_far, path)
        played[role] = "ckpt:" + path
    wins = evaluate(cfg, played["attacker"], played["defender"], eval_trials, _keepout.derive_seed(seed, 99), policy)
    for role in learners:
        os.unlink(os.path.join(save, f".eval-{role}.ckpt"))
    return wins
