"""Gymnasium's and PettingZoo's contracts, as their documentation writes them,
checked on keepout's environments (neither library is in Debian, so these
tests stand in for their checkers), and the one frozen evaluation."""

import copy
import json
import os
import pickle
import subprocess

import numpy as np
import pytest

import keepout

CLI = os.environ.get("KEEPOUT_CLI")


# --- actions the env must take -------------------------------------------------

@pytest.mark.parametrize("role,opponent", [("defender", "random"), ("attacker", "random"), ("attacker", "heuristic"),
                                           ("defender", "heuristic")])
def test_continuous_actions_against_a_keepout_opponent_never_end_in_a_refusal(role, opponent):
    # the opponent's choice used to become an action-line point off the arena in about 4% of decisions, which
    # the env then refused (92 of 200 episodes as defender against random)
    env = keepout.gym_env(role, opponent, action_type="continuous")
    env.action_space.seed(7)
    env.reset(seed=7)
    ended = 0
    for _ in range(120):
        done = False
        while not done:
            _, _, te, tr, _ = env.step(env.action_space.sample())
            done = te or tr
        ended += 1
        env.reset()
    assert ended == 120


def test_a_keepout_opponent_plays_the_same_in_continuous_and_discrete_envs():
    # its choice is made on its action line in both, as keepout play plays it: with the learner standing still,
    # the two games are the same game
    a = keepout.gym_env("defender", "random", action_type="continuous", dtype=np.float64)
    b = keepout.gym_env("defender", "random", dtype=np.float64)
    for seed in (1, 2, 3):
        oa, _ = a.reset(seed=seed)
        ob, _ = b.reset(seed=seed)
        assert np.array_equal(oa, ob)
        done = False
        while not done:
            oa, ra, ta, tra, _ = a.step(None)
            ob, rb, tb, trb, _ = b.step(None)
            assert np.array_equal(oa, ob) and ra == rb and ta == tb
            done = ta or tra


def test_agent_act_in_continuous_play_is_a_point_of_the_arena():
    env = keepout.parallel_env(action_type="continuous")
    agents = keepout.match_agents(env, "random", "random", seed=5, learning=False)
    w, h = env.config.arena_mm
    env.reset(seed=5)
    seen = 0
    for _ in range(40):
        while env.agents:
            acts = {a: agents[a].act(env) for a in env.agents}
            for p in acts.values():
                if p is not None:
                    assert 0 <= p[0] <= w and 0 <= p[1] <= h
                    seen += 1
            env.step({a: p for a, p in acts.items() if p is not None})
        env.reset()
    assert seen > 1000


def test_every_action_form_discrete_contains_is_taken():
    env = keepout.gym_env(dtype=np.float64)
    ref = keepout.gym_env(dtype=np.float64)
    env.reset(seed=3)
    ref.reset(seed=3)
    for form in (np.array(3), np.int64(3), np.int32(3), np.uint8(3), 3):
        assert env.action_space.contains(form) or isinstance(form, int)
        o, *_ = env.step(form)
        r, *_ = ref.step(3)
        assert np.array_equal(o, r)
    for bad, error in ((np.array(3.0), TypeError), (np.array([3]), TypeError), (True, TypeError),
                       (np.array(7), ValueError)):
        with pytest.raises(error):
            env.step(bad)


def test_the_normalized_action_box_is_the_arena_in_minus_one_to_one():
    env = keepout.gym_env("attacker", "still", action_type="continuous", action_scale="normalized",
                          dtype=np.float64)
    mm = keepout.gym_env("attacker", "still", action_type="continuous", dtype=np.float64)
    space = env.action_space
    assert space.dtype == np.float32 and space.shape == (2,)
    assert np.all(space.low == -1) and np.all(space.high == 1)
    w, h = env.config.arena_mm
    env.reset(seed=2)
    mm.reset(seed=2)
    for p in ((0.0, 0.0), (1.0, -1.0), (-0.5, 0.25)):
        o, *_ = env.step(np.array(p, dtype=np.float32))
        q, *_ = mm.step(((np.float32(p[0]) + 1) / 2 * w, (np.float32(p[1]) + 1) / 2 * h))
        assert np.allclose(o, q, atol=1e-9)
    with pytest.raises(ValueError, match="off the arena"):
        env.step(np.array([1.5, 0.0], dtype=np.float32))
    with pytest.raises(ValueError, match="action_scale"):
        keepout.gym_env(action_type="continuous", action_scale="cm")


def test_the_state_space_is_bounded_and_holds_every_state():
    env = keepout.parallel_env(config=None)
    space = env.state_space
    assert np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))
    agents = keepout.match_agents(env, "heuristic", "random", seed=4, learning=False)
    env.reset(seed=4)
    states = 0
    for _ in range(20):
        while env.agents:
            assert space.contains(env.state())
            states += 1
            env.step({a: v for a in env.agents if (v := agents[a].act(env)) is not None})
        for a in agents.values():
            a.end(env)
        env.reset()
    assert states > 100


# --- the vector env: gymnasium's VectorEnv contract ---------------------------

def test_vector_env_metadata_infos_and_copies():
    venv = keepout.gym_vector_env(4, opponent="random", autoreset="same-step")
    assert venv.metadata["autoreset_mode"] is keepout.AutoresetMode.SAME_STEP
    obs, infos = venv.reset(seed=1)
    assert infos == {}
    first = obs.copy()
    ended = 0
    for _ in range(200):
        o, r, te, tr, infos = venv.step(venv.action_space.sample())
        done = te | tr
        if done.any():
            assert set(infos) == {"attacker_won", "_attacker_won"}
            assert np.array_equal(infos["_attacker_won"], done)
            assert np.array_equal(infos["attacker_won"][done], r[done] > 0)
            ended += int(done.sum())
        else:
            assert infos == {}
    assert ended > 10
    assert np.array_equal(obs, first)  # a copy: the next steps left it alone
    views = keepout.gym_vector_env(2, copy=False)
    a, _ = views.reset(seed=1)
    b, *_ = views.step(np.zeros(2, np.int64))
    assert np.shares_memory(a, b)  # copy=False: the env's own buffer, as SyncVectorEnv(copy=False)


def test_vector_env_actions_are_checked_before_any_cast():
    venv = keepout.gym_vector_env(4)
    venv.reset(seed=1)
    with pytest.raises(ValueError, match="out of range"):
        venv.step(np.full(4, 2 ** 32 + 3))  # cast to int32 it would be action 3
    with pytest.raises(ValueError, match="out of range"):
        venv.step(np.full(4, -2))
    with pytest.raises(TypeError):
        venv.step(np.full(4, 3.0))
    venv.step(np.full(4, 3, dtype=np.uint64))


# --- ids, pickling, rendering, the version --------------------------------------

def test_gymnasium_ids_one_a_role_and_a_shipped_game_with_the_games_episode_length():
    specs = {s["id"]: s for s in keepout.env_specs()}
    assert {"keepout/Attacker-v0", "keepout/Defender-v0", "keepout/Attacker-nxt-v0", "keepout/Defender-ssl-v0",
            "keepout/Attacker-report-v0"} <= set(specs)
    registered = []
    assert keepout.register_envs(lambda **kw: registered.append(kw), registry={"keepout/Defender-v0"}) == \
        [i for i in specs if i != "keepout/Defender-v0"]
    for spec in specs.values():
        module, _, name = spec["entry_point"].partition(":")
        cls = getattr(__import__(module, fromlist=[name]), name)
        env = cls(**spec["kwargs"])
        assert env.role == spec["kwargs"]["role"]
        # the longest trial: a robot that never moves, against one that never reaches it, runs to the limit
        env = cls(**dict(spec["kwargs"], opponent="still"))
        env.reset(seed=1)
        steps, done = 0, False
        while not done:
            _, _, te, tr, _ = env.step(None)
            steps, done = steps + 1, te or tr
        assert steps == spec["max_episode_steps"]


@pytest.mark.parametrize("make", [
    lambda: keepout.gym_env("defender", "heuristic", config=keepout.load_config(rules__time_limit_s=20)),
    lambda: keepout.parallel_env(action_type="continuous", action_scale="normalized"),
    lambda: keepout.gym_vector_env(3, opponent="random"),
    lambda: keepout.vector_env(3, opponents={"defender": "random"}),
])
def test_envs_pickle_and_deep_copy_as_built_from_their_arguments(make):
    env = make()
    first = env.reset(seed=11)
    first = first[0] if isinstance(first, tuple) else first
    first = first if isinstance(first, np.ndarray) else first["attacker_0"]
    for other in (pickle.loads(pickle.dumps(env)), copy.deepcopy(env)):
        assert type(other) is type(env) and other.config.dump() == env.config.dump()
        got = other.reset(seed=11)
        got = got[0] if isinstance(got, tuple) else got
        got = got if isinstance(got, np.ndarray) else got["attacker_0"]
        assert np.array_equal(got, first)


def test_render_mode_human_says_what_it_needs():
    env = dict(os.environ)
    try:
        os.environ.pop("DISPLAY", None)
        os.environ.pop("WAYLAND_DISPLAY", None)
        with pytest.raises(RuntimeError, match="needs a display"):
            keepout.gym_env(render_mode="human")
        pytest.importorskip("tkinter")  # Debian's python3-tk (scripts/setup.sh installs it)
        os.environ["DISPLAY"] = ":987"  # no such display
        e = keepout.parallel_env(render_mode="human")
        assert "human" in e.metadata["render_modes"]
        with pytest.raises(RuntimeError, match="cannot open a window"):
            e.reset(seed=1)
    finally:
        os.environ.clear()
        os.environ.update(env)


@pytest.mark.skipif(not CLI, reason="KEEPOUT_CLI is not set")
def test_the_version_is_the_command_lines():
    out = subprocess.run([CLI, "--version"], capture_output=True, text=True, check=True).stdout
    assert out.split()[1] == keepout.__version__


# --- one frozen evaluation ------------------------------------------------------

def _played(env, agents, trials):
    wins = 0
    env.reset(seed=1)
    for t in range(trials):
        if t:
            env.reset()
        while env.agents:
            acts = {a: agents[a].act(env) for a in env.agents}
            _, r, *_ = env.step({a: v for a, v in acts.items() if v is not None})
        for a in agents.values():
            a.end(env)
        wins += r["attacker_0"] > 0
    return wins


def test_learning_false_plays_a_fresh_learner_frozen_as_keepout_evaluate_does():
    # a fresh grawolf with learning=False used to learn as it played (104 wins of 200 where frozen gives 102)
    env = keepout.parallel_env()
    frozen = keepout.evaluate(None, "grawolf", "random", 200, 1, "sample")
    assert _played(env, keepout.match_agents(env, "grawolf", "random", seed=1, learning=False), 200) == \
        frozen["attacker_wins"]
    agent = keepout.Agent(env, "grawolf", "attacker_0", seed=keepout.derive_seed(1, 1), learning=False)
    others = keepout.match_agents(env, "grawolf", "random", seed=1, learning=False)
    assert _played(env, {"attacker_0": agent, "defender_0": others["defender_0"]}, 200) == frozen["attacker_wins"]
    # the learning one differs: the test can fail
    assert _played(env, keepout.match_agents(env, "grawolf", "random", seed=1, learning=True), 200) != \
        frozen["attacker_wins"]


def test_deep_evaluate_is_keepout_evaluate():
    pytest.importorskip("torch")
    from keepout import deep

    for policy in ("sample", "greedy"):
        want = keepout.evaluate(None, "heuristic", "grawolf", 150, 3, policy)
        assert want["policy"] == policy and want["trials"] == 150
        assert deep.evaluate(None, "heuristic", "grawolf", 150, 3, policy) == want["attacker_win_fraction"]
    assert keepout.evaluate()["policy"] == keepout.load_config().evaluation


# --- runs keep their curves ---------------------------------------------------------

@pytest.mark.skipif(not CLI, reason="KEEPOUT_CLI is not set")
def test_train_save_keeps_its_curve_and_keepout_plot_draws_it(tmp_path):
    r = subprocess.run([CLI, "train", "--trials", "600", "--block", "200", "--eval", "50", "--save", str(tmp_path),
                        "--json"], capture_output=True, text=True, check=True)
    out = json.loads(r.stdout)
    assert out["curve_csv"] == str(tmp_path / "curve.csv")
    lines = (tmp_path / "curve.csv").read_text().splitlines()
    assert lines[0] == ("block,trials,block_trials,attacker_wins,attacker_win_fraction,ci95_lo,ci95_hi,seconds,"
                        "frozen_sample,frozen_greedy")
    rows = [dict(zip(lines[0].split(","), line.split(","))) for line in lines[1:]]
    assert [int(r["trials"]) for r in rows] == [200, 400, 600]
    for r, p in zip(rows, out["curve"]):
        assert int(r["attacker_wins"]) == p["attacker_wins"]
        assert float(r["attacker_win_fraction"]) == pytest.approx(p["attacker_wins_fraction"], abs=1e-6)
        assert float(r["ci95_lo"]) == pytest.approx(p["attacker_wins_ci95"][0], abs=1e-6)
        assert float(r["frozen_greedy"]) == pytest.approx(p["frozen_greedy"], abs=1e-6)
    assert (tmp_path / "curve.csv").stat().st_mode & 0o777 == (tmp_path / "attacker.ckpt").stat().st_mode & 0o777
    if subprocess.run(["/usr/bin/python3", "-c", "import matplotlib"], capture_output=True).returncode == 0:
        p = subprocess.run([CLI, "plot", str(tmp_path / "curve.csv"), "-o", str(tmp_path / "curve.png")],
                           capture_output=True, text=True)
        assert p.returncode == 0, p.stderr
        assert (tmp_path / "curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (tmp_path / "not.csv").write_text("x,y\n1,2\n")
    p = subprocess.run([CLI, "plot", str(tmp_path / "not.csv"), "-o", str(tmp_path / "n.png")], capture_output=True,
                       text=True)
    assert p.returncode != 0 and "not a learning curve" in p.stderr and not (tmp_path / "n.png").exists()
