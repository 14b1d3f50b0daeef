"""Observations ready for a network (dtype, bounds, normalize, the agent
indicator), the single-agent Gymnasium environment and its vector version,
against keepout play and against each other."""

import json
import os
import subprocess

import numpy as np
import pytest

import keepout

CLI = os.environ.get("KEEPOUT_CLI", "keepout")
ROOT = os.path.join(os.path.dirname(__file__), "..", "..")
REPORT = os.path.join(ROOT, "configs", "report.toml")
TEAMS = os.path.join(ROOT, "configs", "team2v2.toml")


def play_random(env, trials, seed):
    """every agent's observations over `trials` random trials"""
    seen = {a: [] for a in env.possible_agents}
    for t in range(trials):
        obs, _ = env.reset(seed=seed if t == 0 else None)
        while env.agents:
            for a, o in obs.items():
                seen[a].append(o)
            obs, *_ = env.step({a: env.action_space(a).sample() for a in env.agents})
        for a, o in obs.items():
            seen[a].append(o)
    return {a: np.array(v) for a, v in seen.items()}


def test_observations_are_float32_by_default_and_float64_on_request():
    env = keepout.parallel_env()
    obs, _ = env.reset(seed=1)
    for a in env.possible_agents:
        assert obs[a].dtype == np.float32 and env.observation_space(a).dtype == np.float32
        assert env.observation_space(a).contains(obs[a])
    wide = keepout.parallel_env(dtype=np.float64)
    obs64, _ = wide.reset(seed=1)
    assert obs64["attacker_0"].dtype == np.float64
    assert np.array_equal(obs64["attacker_0"].astype(np.float32), obs["attacker_0"])
    assert keepout.vector_env(2).reset(1).dtype == np.float32
    for bad in (np.int32, "float16", 3):
        with pytest.raises(TypeError, match="dtype: .*expected numpy.float32"):
            keepout.parallel_env(dtype=bad)


@pytest.mark.parametrize("config,obs_type", [(None, "features"), (REPORT, "features"), (TEAMS, "features"),
                                             (None, "raw"), (TEAMS, "raw")])
def test_every_space_is_finite_and_holds_the_games_own_values_unclipped(config, obs_type):
    env = keepout.parallel_env(config=config, obs_type=obs_type, dtype=np.float64)
    layout = env.observations_layout
    for a in env.possible_agents:
        sp = env.observation_space(a)
        assert np.all(np.isfinite(sp.low)) and np.all(np.isfinite(sp.high)) and np.all(sp.low <= sp.high)
    seen = play_random(env, 60, seed=3)
    for i, a in enumerate(env.possible_agents):
        sp = env.observation_space(a)
        assert np.all(seen[a] >= sp.low) and np.all(seen[a] <= sp.high), a
    # and the bounds are tight where the game reaches them: the speeds reach the top speed (to 1%)
    if obs_type == "features" and config is None:
        top = env.config.max_speed_mm_s
        assert seen["attacker_0"][:, 3].max() > 0.99 * top[0]
        assert seen["attacker_0"][:, 5].max() > 0.99 * top[1]
    # nothing was clipped: the C++ values as they are
    env.reset(seed=3)
    raw = env.core.observations()
    assert np.array_equal(layout.transform(raw.copy()), raw)


def test_tracking_noise_is_clipped_into_the_space():
    env = keepout.parallel_env(observation__velocity_noise_mm_s=800.0, observation__position_noise_mm=200.0)
    seen = play_random(env, 30, seed=2)
    for a in env.possible_agents:
        assert all(env.observation_space(a).contains(o) for o in seen[a])
    # the noise does reach beyond the top speed, so the clipping is what keeps it in
    assert np.isclose(seen["attacker_0"][:, 3].max(), env.config.max_speed_mm_s[0])


@pytest.mark.parametrize("config", [None, TEAMS])
def test_normalize_divides_by_the_games_scale_into_minus_one_one(config):
    plain = keepout.parallel_env(config=config, dtype=np.float64)
    scaled = keepout.parallel_env(config=config, normalize=True, dtype=np.float64)
    a_obs = play_random(plain, 20, seed=5)
    b_obs = play_random(scaled, 20, seed=5)
    for a in plain.possible_agents:
        width = a_obs[a].shape[1]
        assert np.allclose(b_obs[a], a_obs[a] / keepout._env.observation_scale(plain.config, width), rtol=0, atol=1e-12)
        assert np.all(np.abs(b_obs[a]) <= 1.0)
        sp = scaled.observation_space(a)
        assert np.all(sp.low >= -1) and np.all(sp.high <= 1) and sp.high.max() == 1.0
    raw = keepout.parallel_env(config=config, obs_type="raw", normalize=True)
    r_obs = play_random(raw, 10, seed=5)
    for a in raw.possible_agents:
        assert np.all(np.abs(r_obs[a]) <= 1.0) and r_obs[a].max() > 0.5


def test_agent_indicator_gives_the_role_and_in_teams_the_index_and_one_shape():
    env = keepout.parallel_env(agent_indicator=True)
    obs, _ = env.reset(seed=1)
    assert np.array_equal(obs["attacker_0"][7:], [1, 0]) and np.array_equal(obs["defender_0"][7:], [0, 1])
    # the two roles no longer see one vector
    assert not np.array_equal(obs["attacker_0"], obs["defender_0"])
    assert np.array_equal(obs["attacker_0"][:7], obs["defender_0"][:7])
    # 2 v 1: attackers see 11 values, the defender 7, but with the indicator all one width and stackable
    cfg = {"teams.attackers": 2}
    plain = keepout.parallel_env(**cfg)
    assert [plain.observation_space(a).shape for a in plain.possible_agents] == [(11,), (11,), (7,)]
    env = keepout.parallel_env(agent_indicator=True, **cfg)
    obs, _ = env.reset(seed=2)
    stacked = np.stack([obs[a] for a in env.possible_agents])
    assert stacked.shape == (3, 11 + 2 + 2)
    assert np.array_equal(stacked[:, 11:], [[1, 0, 1, 0], [1, 0, 0, 1], [0, 1, 1, 0]])
    assert np.all(stacked[2, 7:11] == 0)  # the defender has no team-mate: padding
    for a in env.possible_agents:
        assert env.observation_space(a).shape == (15,) and env.observation_space(a).contains(obs[a])
    venv = keepout.vector_env(3, agent_indicator=True, **cfg)
    v = venv.reset(seed=1)
    assert v.shape == (3, 3, 15) and np.array_equal(v[:, :, 11:], np.broadcast_to(stacked[:, 11:], (3, 3, 4)))
    with pytest.raises(TypeError, match="agent_indicator"):
        keepout.parallel_env(agent_indicator="yes")
    with pytest.raises(TypeError, match="normalize"):
        keepout.parallel_env(normalize=1)


def test_vector_env_observations_are_parallel_envs():
    venv = keepout.vector_env(3, normalize=True, agent_indicator=True)
    got = venv.reset(seed=7)
    for e in range(3):
        env = keepout.parallel_env(normalize=True, agent_indicator=True)
        obs, _ = env.reset(seed=keepout.derive_seed(7, e))
        assert np.array_equal(got[e], np.stack([obs[a] for a in env.possible_agents]))
    # deep's float64, unscaled: the C++ buffer itself, as before
    plain = keepout.vector_env(2, dtype=np.float64)
    assert plain.reset(1) is plain._raw


# --- the Gymnasium environment ------------------------------------------------

def test_gym_env_follows_the_gymnasium_api():
    env = keepout.gym_env(render_mode="rgb_array")
    assert env.observation_space.shape == (7,) and env.action_space.n == 7
    assert env.metadata["render_modes"] == ["human", "rgb_array"] and env.metadata["render_fps"] == 10
    assert env.unwrapped is env and env.spec is None and env.render_mode == "rgb_array"
    obs, info = env.reset(seed=4)
    assert env.observation_space.contains(obs) and info["agent"] == "attacker_0" and info["in_play"]
    assert isinstance(env.np_random, np.random.Generator)
    env.np_random = np.random.default_rng(3)  # settable, as Gymnasium's
    assert env.np_random.integers(1000) == np.random.default_rng(3).integers(1000)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3
    steps, ended = 0, 0
    while ended < 5:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert isinstance(reward, float) and isinstance(terminated, bool) and isinstance(truncated, bool)
        assert env.observation_space.contains(obs)
        steps += 1
        if terminated or truncated:
            assert reward in (1.0, -1.0) and info["outcome"] in ("attacker_wins", "impeded", "timeout")
            with pytest.raises(RuntimeError, match="trial is over"):
                env.step(0)
            ended += 1
            obs, info = env.reset()
        else:
            assert reward == 0.0
    assert keepout.gym_env().render() is None
    env.close()


def test_gym_env_defender_and_continuous_actions():
    env = keepout.gym_env(role="defender", opponent="heuristic", continuous=True, normalize=True)
    assert env.agent == "defender_0" and env.action_space.shape == (2,)
    obs, _ = env.reset(seed=2)
    assert np.all(np.abs(obs) <= 1)
    obs, reward, *_ = env.step(env.action_space.sample())
    assert reward == 0.0


def run_fixed(env, action, trials, seed):
    wins, trajectory = 0, []
    for t in range(trials):
        obs, _ = env.reset(seed=seed if t == 0 else None)
        done = False
        while not done:
            obs, reward, term, trunc, _ = env.step(action)
            trajectory.append(obs.copy())
            done = term or trunc
        wins += reward > 0
    return wins, np.array(trajectory)


@pytest.mark.parametrize("opponent", ["random", "heuristic"])
def test_gym_env_plays_as_keepout_play_with_the_same_seed(opponent):
    """the learner's fixed action 2 against `opponent`, seed 9: the wins `keepout play --attacker fixed:2` counts"""
    out = subprocess.run([CLI, "play", "--attacker", "fixed:2", "--defender", opponent, "--seed", "9",
                          "--trials", "40", "--json"], check=True, capture_output=True, text=True)
    expected = json.loads(out.stdout)["attacker_wins"]
    wins, _ = run_fixed(keepout.gym_env(opponent=opponent, dtype=np.float64), 2, 40, seed=9)
    assert wins == expected


def test_gym_env_seeding_is_reproducible():
    a = run_fixed(keepout.gym_env(), 3, 6, seed=11)[1]
    b = run_fixed(keepout.gym_env(), 3, 6, seed=11)[1]
    env = keepout.gym_env()
    run_fixed(env, 5, 3, seed=2)  # played before: a seeded reset starts afresh
    c = run_fixed(env, 3, 6, seed=11)[1]
    assert np.array_equal(a, b) and np.array_equal(a, c)
    assert not np.array_equal(a, run_fixed(keepout.gym_env(), 3, 6, seed=12)[1][:len(a)]) or len(a) == 0
    # without a seed, two fresh environments differ
    x = run_fixed(keepout.gym_env(), 3, 3, seed=None)[1]
    y = run_fixed(keepout.gym_env(), 3, 3, seed=None)[1]
    assert x.shape != y.shape or not np.array_equal(x, y)


def test_a_python_callable_plays_the_other_side():
    calls = []

    def defender(observation, info):
        calls.append((observation.copy(), info))
        return 4

    env = keepout.gym_env(opponent=defender, dtype=np.float64)
    got = run_fixed(env, 1, 5, seed=3)
    assert calls and all(i["agent"] == "defender_0" and i["in_play"] for _, i in calls)
    # it saw the defender's own observation, and it plays as fixed:4 does
    assert np.array_equal(calls[0][0], env.parallel.observations_layout.transform(
        _first_observations(seed=3))[1])
    same = run_fixed(keepout.gym_env(opponent="fixed:4", dtype=np.float64), 1, 5, seed=3)
    assert got[0] == same[0] and np.array_equal(got[1], same[1])


def _first_observations(seed):
    env = keepout.parallel_env(dtype=np.float64)
    env.reset(seed=seed)
    return env.core.observations()


def test_teams_need_their_teammates_named():
    with pytest.raises(ValueError, match="teammates: the attackers are a team of 2; say who plays attacker_1"):
        keepout.gym_env(config=TEAMS)
    env = keepout.gym_env(role="attacker_1", opponent="heuristic", teammates="random", config=TEAMS,
                          agent_indicator=True)
    obs, info = env.reset(seed=1)
    assert env.agent == "attacker_1" and obs.shape == (15,) and np.array_equal(obs[11:], [1, 0, 0, 1])
    done = False
    while not done:
        obs, reward, term, trunc, info = env.step(0)
        done = term or trunc
    assert reward in (1.0, -1.0)


@pytest.mark.parametrize("kwargs,error,match", [
    ({"role": "goalie"}, ValueError, "role: 'goalie': expected \"attacker\", \"defender\" or an agent"),
    ({"role": 1}, TypeError, "role: 1; expected"),
    ({"opponent": "grawolf"}, ValueError, "opponent: 'grawolf' is a learner"),
    ({"opponent": 3}, TypeError, "opponent: 3; expected a keepout agent name"),
    ({"opponent": "nobody"}, ValueError, "unknown agent 'nobody'"),
    ({"opponent": "fixed:9"}, ValueError, r"fixed:K takes an action index K in \[0, 7\)"),
    ({"opponent": "ckpt:/nonexistent.ckpt"}, Exception, "nonexistent.ckpt"),
])
def test_bad_arguments_are_clear_errors_at_construction(kwargs, error, match):
    with pytest.raises(error, match=match):
        keepout.gym_env(**kwargs)


def test_bad_steps_are_errors():
    env = keepout.gym_env()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)
    env.reset(seed=1)
    with pytest.raises(ValueError, match="out of range"):
        env.step(7)
    with pytest.raises(TypeError, match="expected an action index"):
        env.step(1.5)


# --- the vector version --------------------------------------------------------

def test_gym_vector_env_game_e_is_gym_env_seeded_derive_seed():
    venv = keepout.gym_vector_env(3, opponent="random", dtype=np.float64, autoreset="same-step")
    assert venv.single_observation_space.shape == (7,) and venv.observation_space.shape == (3, 7)
    assert venv.action_space.shape == (3,) and venv.metadata["autoreset_mode"] is keepout.AutoresetMode.SAME_STEP
    obs, infos = venv.reset(seed=5)
    assert obs.shape == (3, 7) and infos == {}
    singles = [keepout.gym_env(opponent="random", dtype=np.float64) for _ in range(3)]
    for e, env in enumerate(singles):
        o, _ = env.reset(seed=keepout.derive_seed(5, e))
        assert np.array_equal(o, obs[e])
    done = np.zeros(3, bool)
    for _ in range(2000):
        obs, rewards, term, trunc, _ = venv.step(np.full(3, 2))
        for e, env in enumerate(singles):
            if done[e]:
                continue
            o, r, te, tr, _ = env.step(2)
            assert r == rewards[e] and te == term[e] and tr == trunc[e]
            if te or tr:
                done[e] = True  # same-step: the vector's observation is already the next trial's
            else:
                assert np.array_equal(o, obs[e])
        if done.all():
            break
    assert done.all()


def test_gym_vector_env_next_step_and_a_python_opponent():
    seen = []

    def defender(observations, info):
        seen.append(observations.shape)
        return np.full(len(observations), 4)

    venv = keepout.gym_vector_env(2, opponent=defender)
    assert venv.metadata["autoreset_mode"] is keepout.AutoresetMode.NEXT_STEP
    assert venv.metadata["autoreset_mode"].value == "NextStep"  # gymnasium's value
    obs, _ = venv.reset(seed=3)
    ref = keepout.gym_vector_env(2, opponent="fixed:4")
    ref_obs, _ = ref.reset(seed=3)
    for _ in range(300):
        a = venv.action_space.sample()
        got = venv.step(a)
        want = ref.step(a)
        for x, y in zip(got[:4], want[:4]):
            assert np.array_equal(x, y)
    assert seen[0] == (2, 7)
    with pytest.raises(ValueError, match="expected 2 integer actions"):
        bad = keepout.gym_vector_env(2, opponent=lambda o, i: np.zeros(2))
        bad.reset(seed=1)
        bad.step(np.zeros(2, np.int64))
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros(3, np.int64))
    with pytest.raises(TypeError, match="integers"):
        venv.step(np.zeros(2))
