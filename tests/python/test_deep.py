"""keepout.deep: PPO and DQN learn, their networks are keepout checkpoints
that keepout's own forward pass evaluates as PyTorch does, and the command
line refuses bad options (docs/PYTHON.md, "Deep RL")."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import keepout

torch = pytest.importorskip("torch", reason="keepout.deep needs PyTorch (Debian: python3-torch)")
from keepout import deep  # noqa: E402
from keepout.deep._common import Side, mlp, save_policy  # noqa: E402

CLI = os.environ.get("KEEPOUT_CLI")


def random_observations(n, rng, width=7):
    """observations in the game's ranges: distances, angles, speeds"""
    cfg = keepout.load_config()
    scale = keepout._env.observation_scale(cfg, width)
    kinds = rng.uniform(-1, 1, (n, width))
    return kinds * scale


@pytest.mark.parametrize("activation,output,algorithm", [("tanh", "logits", "ppo"), ("relu", "q-values", "dqn")])
def test_keepouts_forward_pass_is_pytorchs_to_1e5(tmp_path, activation, output, algorithm):
    torch.manual_seed(3)
    cfg = keepout.load_config()
    side = Side(cfg, "attacker", [0], 7)
    net = mlp(7, (64, 64), cfg.actions, activation, last_std=1.0)
    path = tmp_path / "a.ckpt"
    save_policy(cfg, "attacker", algorithm, output, 0.05, side, net, 10, path)
    assert keepout._keepout.checkpoint_kind(str(path)) == algorithm
    obs = random_observations(500, np.random.default_rng(1))
    ours = keepout._keepout.mlp_outputs(str(path), obs)
    with torch.no_grad():
        theirs = net(torch.as_tensor(obs / side.scale, dtype=torch.float32)).double().numpy()
    assert ours.shape == theirs.shape == (500, cfg.actions)
    assert np.max(np.abs(ours - theirs)) < 1e-5
    # and a network of another shape is refused, naming what does not fit
    with pytest.raises(ValueError, match=r"obs: expected shape \(n, 7\)"):
        keepout._keepout.mlp_outputs(str(path), obs[:, :5])


def test_a_checkpoint_of_another_shape_is_refused(tmp_path):
    cfg = keepout.load_config()
    side = Side(cfg, "attacker", [0], 7)
    with pytest.raises(ValueError, match="layer 0 takes 5 inputs; the observation gives 7"):
        save_policy(cfg, "attacker", "ppo", "logits", 0.0, side, mlp(5, (8,), 7, "tanh"), 0, tmp_path / "x.ckpt")
    with pytest.raises(ValueError, match="the last layer gives 4 outputs for 7 actions"):
        save_policy(cfg, "attacker", "ppo", "logits", 0.0, side, mlp(7, (8,), 4, "tanh"), 0, tmp_path / "x.ckpt")
    assert not (tmp_path / "x.ckpt").exists()
    # a 1 v 1 network in a 2 v 1 game: the observation is 11 wide there
    path = tmp_path / "one.ckpt"
    save_policy(cfg, "attacker", "ppo", "logits", 0.0, side, mlp(7, (8,), 7, "tanh"), 0, path)
    env = keepout.parallel_env(teams__attackers=2)
    with pytest.raises(RuntimeError, match="a ppo network of 7 inputs; this game gives a attacker 11"):
        keepout.Agent(env, f"ckpt:{path}", "attacker_0")


def test_saved_policy_plays_in_keepout_as_it_did_in_pytorch(tmp_path):
    """save -> C++ load -> the same actions: greedy, keepout's agent picks the network's argmax"""
    summary = deep.train(deep.ALGORITHMS, attacker="ppo", defender="random", trials=200, seed=4, num_envs=4,
                         block=200, save=tmp_path)
    assert summary["trials"] >= 200
    path = tmp_path / "attacker.ckpt"
    env = keepout.parallel_env(evaluation__policy="greedy")
    agent = keepout.Agent(env, f"ckpt:{path}", "attacker_0")
    assert agent.name == "ppo"
    compared = 0
    for trial in range(5):
        obs, _ = env.reset(seed=trial)
        while env.agents:
            x = obs["attacker_0"]
            ours = agent.act(env)
            theirs = int(np.argmax(keepout._keepout.mlp_outputs(str(path), x[None, :])[0]))
            assert ours == theirs
            compared += 1
            obs, *_ = env.step({"attacker_0": ours, "defender_0": env.action_space("defender_0").sample()})
        agent.end(env)
    assert compared > 20


def _floor_and_trained(algo, tmp_path, trials):
    deep.train(deep.ALGORITHMS, attacker=algo, defender="random", trials=trials, seed=1, num_envs=8,
               block=trials, save=tmp_path)
    trained = deep.evaluate(None, f"ckpt:{tmp_path / 'attacker.ckpt'}", "random", 1000, 7, "greedy")
    floor = deep.evaluate(None, "random", "random", 1000, 7, "greedy")
    return floor, trained


@pytest.mark.parametrize("algo,trials", [("ppo", 1200), ("dqn", 800)])
def test_each_algorithm_learns_to_beat_the_random_defender(tmp_path, algo, trials):
    """against the random defender the random attacker wins 0.57 (1,000 trials, seed 7); a few hundred
    trials of either algorithm take its greedy policy clearly above that (0.9 measured for both)"""
    floor, trained = _floor_and_trained(algo, tmp_path, trials)
    assert 0.5 < floor < 0.65
    assert trained > floor + 0.15, (floor, trained)


def test_same_seed_same_checkpoint_and_curve(tmp_path):
    runs = []
    for k in range(2):
        d = tmp_path / f"run{k}"
        s = deep.train(deep.ALGORITHMS, attacker="dqn", defender="ppo", trials=150, seed=9, num_envs=4, block=50,
                       save=d, settings={"dqn": {"learning_starts": 100}})
        runs.append(((d / "attacker.ckpt").read_bytes(), (d / "defender.ckpt").read_bytes(),
                     [p["train_attacker_wins"] for p in s["curve"]]))
    assert runs[0] == runs[1]
    assert len(runs[0][2]) == 3
    other = deep.train(deep.ALGORITHMS, attacker="dqn", defender="ppo", trials=150, seed=10, num_envs=4, block=50,
                       save=tmp_path / "other", settings={"dqn": {"learning_starts": 100}})
    assert (tmp_path / "other" / "attacker.ckpt").read_bytes() != runs[0][0]
    assert other["trials"] >= 150


def test_a_block_smaller_than_a_step_makes_one_point_a_step():
    """with 8 games a step can end several blocks of 1 trial: one point, never a block of no trials"""
    s = deep.train(deep.ALGORITHMS, attacker="ppo", defender="random", trials=40, seed=2, num_envs=8, block=1)
    trials = [p["trials"] for p in s["curve"]]
    assert trials == sorted(set(trials)) and trials[-1] == s["trials"] >= 40
    assert len(trials) < 40  # some steps ended several trials at once
    assert all(0.0 <= p["train_attacker_wins"] <= 1.0 for p in s["curve"])


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "keepout.deep", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=300)


@pytest.mark.parametrize("args,message", [
    (["train", "--trials", "0"], "--trials: 0; expected at least 1"),
    (["train", "--algo", "a2c"], "invalid choice: 'a2c'"),
    (["train", "--defender", "bogus"], "keepout.deep: unknown agent 'bogus'"),
    (["train", "--attacker", "random"], "nothing to learn"),
    (["train", "--defender", "grawolf"], "opponent 'grawolf' (robot 1): an opponent plays frozen"),
    (["train", "--set", "rules.nope=3"], "unknown key 'rules.nope'"),
    (["train", "--ppo-num-steps", "2.5"], "--ppo-num-steps: '2.5'; expected an integer"),
    (["train", "--ppo-gamma", "1.5"], "ppo: gamma 1.5; expected a number in [0, 1]"),
    (["train", "--ppo-hidden", "64,0"], "expected layer widths"),
    (["train", "--dqn-gamma", "0.5"], "--dqn-* settings given, but no side learns with dqn"),
    (["train", "--eval", "10"], "--eval plays saved checkpoints: give --save DIR"),
])
def test_bad_options_exit_2_with_a_clear_message(args, message):
    r = _cli(*args)
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert message in r.stderr
    assert "Traceback" not in r.stderr


def test_command_line_trains_saves_and_keepout_plays_it(tmp_path):
    r = _cli("train", "--algo", "ppo", "--trials", "100", "--block", "50", "--num-envs", "4", "--seed", "2",
             "--save", str(tmp_path), "--json")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["algorithms"] == {"attacker": "ppo"}
    assert [p["trials"] for p in summary["curve"]] == [50, 100]
    assert "100/100 trials" in r.stderr
    curve = (tmp_path / "curve.csv").read_text().splitlines()
    # keepout train --save's columns, then the agent-steps
    assert curve[0] == "block,trials,block_trials,attacker_wins,attacker_win_fraction,ci95_lo,ci95_hi,seconds,agent_steps"
    rows = [dict(zip(curve[0].split(","), line.split(","))) for line in curve[1:]]
    assert [r["trials"] for r in rows] == ["50", "100"] and [r["block"] for r in rows] == ["1", "2"]
    for r, p in zip(rows, summary["curve"]):
        assert float(r["attacker_win_fraction"]) == pytest.approx(p["train_attacker_wins"], abs=1e-6)
        assert float(r["ci95_lo"]) <= float(r["attacker_win_fraction"]) <= float(r["ci95_hi"])
    # written with the user's umask, as keepout's checkpoints are (it was 0600)
    assert (tmp_path / "curve.csv").stat().st_mode & 0o777 == (tmp_path / "attacker.ckpt").stat().st_mode & 0o777
    assert json.loads((tmp_path / "summary.json").read_text())["seed"] == 2
    assert not (tmp_path / "defender.ckpt").exists()
    if CLI:
        p = subprocess.run([CLI, "play", "--attacker", f"ckpt:{tmp_path / 'attacker.ckpt'}", "--defender", "random",
                            "--trials", "50", "--json"], capture_output=True, text=True, timeout=60)
        assert p.returncode == 0, p.stderr
        assert json.loads(p.stdout)["trials"] == 50
    # a --save that cannot be made fails before any training (exit 1, a file error)
    blocked = tmp_path / "a_file"
    blocked.write_text("")
    r = _cli("train", "--trials", "100000000", "--save", str(blocked / "run"))
    assert r.returncode == 1 and "keepout.deep:" in r.stderr and "Traceback" not in r.stderr
    # a deep checkpoint where a tile-coded one is expected is refused by name
    with pytest.raises(Exception, match="not a deep policy|a grawolf checkpoint"):
        g = keepout.Agent(keepout.parallel_env(), "grawolf", "attacker_0")
        g.save(tmp_path / "g.ckpt")
        keepout._keepout.mlp_outputs(str(tmp_path / "g.ckpt"), np.zeros((1, 7)))


@pytest.mark.skipif(not CLI, reason="needs the keepout binary (KEEPOUT_CLI)")
def test_challenge_and_the_robot_loop_take_a_deep_policy(tmp_path):
    deep.train(deep.ALGORITHMS, attacker="random", defender="dqn", trials=60, seed=3, num_envs=4, block=60,
               save=tmp_path, settings={"dqn": {"learning_starts": 50}})
    policy = f"ckpt:{tmp_path / 'defender.ckpt'}"
    c = subprocess.run([CLI, "challenge", "--policy", policy, "--trials", "200", "--eval", "100", "--json"],
                       capture_output=True, text=True, timeout=120)
    assert c.returncode == 0, c.stderr
    out = json.loads(c.stdout)
    assert out["policy_role"] == "defender" and out["eval_trials"] == 100
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    t = subprocess.run([CLI, "transfer", "--config", os.path.join(root, "configs", "robots_ssl.toml"), "--attacker",
                        "heuristic", "--defender", policy, "--trials", "2", "--set", "ssl_sim.time_scale=8",
                        "--set", "session.learn=false", "--json"], capture_output=True, text=True, timeout=300)
    if "keepout-robot" in t.stderr and "not built" in t.stderr:
        pytest.skip("keepout-robot is not built (OpenCV)")
    assert t.returncode == 0, t.stderr
    assert json.loads(t.stdout)["robot"]["trials"] >= 1
    assert "trained in another game" in t.stderr  # the SSL rig's game is not the open game it learned in


def test_save_checkpoint_makes_any_torch_policy_on_normalised_observations_a_keepout_agent(tmp_path):
    """a network a user trained on gym_env(normalize=True) plays in C++ as PyTorch computes it"""
    torch.manual_seed(5)
    net = torch.nn.Sequential(torch.nn.Linear(7, 32), torch.nn.ReLU(), torch.nn.Linear(32, 7))
    path = tmp_path / "mine.ckpt"
    deep.save_checkpoint(net, path, role="defender", trials=123)
    env = keepout.gym_env(role="defender", dtype=np.float64)
    scaled = keepout.gym_env(role="defender", normalize=True, dtype=np.float64)
    xs, ys = [], []
    for env_, out in ((env, xs), (scaled, ys)):
        obs, _ = env_.reset(seed=4)
        for _ in range(40):
            out.append(obs)
            obs, _, term, trunc, _ = env_.step(2)
            if term or trunc:
                obs, _ = env_.reset()
    ours = keepout._keepout.mlp_outputs(str(path), np.array(xs))  # the game's values: the checkpoint scales them
    theirs = net(torch.as_tensor(np.array(ys), dtype=torch.float64).float()).detach().double().numpy()
    assert np.abs(ours - theirs).max() < 1e-5
    subprocess.run([CLI, "play", "--defender", f"ckpt:{path}", "--trials", "3"], check=True, capture_output=True)
    with pytest.raises(ValueError, match="11 inputs; a defender's feature observation has 7"):
        deep.save_checkpoint(torch.nn.Sequential(torch.nn.Linear(11, 7)), tmp_path / "x.ckpt", role="defender")
    with pytest.raises(ValueError, match="a Dropout layer"):
        deep.save_checkpoint(torch.nn.Sequential(torch.nn.Linear(7, 7), torch.nn.Dropout()), tmp_path / "x.ckpt")
    with pytest.raises(TypeError, match="expected a torch.nn.Sequential"):
        deep.save_checkpoint(torch.nn.Linear(7, 7), tmp_path / "x.ckpt")
    assert not (tmp_path / "x.ckpt").exists()


def test_tensorboard_logs_the_curves_scalars(tmp_path, monkeypatch):
    import sys
    import types

    logged = []

    class Writer:  # torch.utils.tensorboard.SummaryWriter's interface, as its documentation gives it
        def __init__(self, log_dir):
            logged.append(("dir", log_dir))

        def add_scalar(self, tag, value, step):
            logged.append((tag, value, step))

        def flush(self):
            pass

        def close(self):
            logged.append(("closed",))

    monkeypatch.setitem(sys.modules, "torch.utils.tensorboard", types.SimpleNamespace(SummaryWriter=Writer))
    s = deep.train(deep.ALGORITHMS, attacker="ppo", trials=40, block=20, num_envs=4, seed=3,
                   tensorboard=tmp_path / "tb", settings={"ppo": {"num_steps": 16}})
    assert logged[0] == ("dir", str(tmp_path / "tb")) and logged[-1] == ("closed",)
    wins = [(v, step) for tag, *rest in logged[1:-1] if tag == "keepout/train_attacker_wins" for v, step in [rest]]
    assert wins == [(p["train_attacker_wins"], p["trials"]) for p in s["curve"]]
    monkeypatch.setitem(sys.modules, "torch.utils.tensorboard", None)  # not importable
    with pytest.raises(ValueError, match="tensorboard"):
        deep.train(deep.ALGORITHMS, attacker="ppo", trials=10, tensorboard=tmp_path / "tb2")
