"""The PettingZoo Parallel contract, seeding against `keepout play --record`,
configs and their errors, rendering, and the vector environment."""

import json
import os
import subprocess

import numpy as np
import pytest

import keepout

CLI = os.environ.get("KEEPOUT_CLI", "keepout")


def random_actions(env):
    return {a: env.action_space(a).sample() for a in env.agents}


def test_parallel_api_contract():
    env = keepout.parallel_env()
    assert env.possible_agents == ["attacker_0", "defender_0"]
    assert env.agents == []
    for a in env.possible_agents:  # the same object at every call
        assert env.observation_space(a) is env.observation_space(a)
        assert env.action_space(a) is env.action_space(a)
        assert env.action_space(a).n == 7
        assert env.observation_space(a).shape == (7,)
    assert env.unwrapped is env and set(env.observation_spaces) == set(env.action_spaces) == set(env.possible_agents)
    obs, infos = env.reset(seed=4)
    assert set(obs) == set(infos) == set(env.agents) == set(env.possible_agents)
    steps = 0
    while env.agents:
        live = list(env.agents)
        for a in live:
            assert env.observation_space(a).contains(obs[a]), (a, obs[a])
        obs, rewards, terms, truncs, infos = env.step(random_actions(env))
        for d in (obs, rewards, terms, truncs, infos):
            assert set(d) == set(live)
        steps += 1
        assert steps <= env.config.time_limit_s / env.config.decision_period_s + 1
    # the trial ended by the game's rules: every agent terminated, zero-sum final rewards
    assert all(terms.values()) and not any(truncs.values())
    assert rewards["attacker_0"] == -rewards["defender_0"] != 0
    assert infos["attacker_0"]["outcome"] in ("attacker_wins", "impeded", "timeout")
    with pytest.raises(RuntimeError):
        env.step({})


def test_max_cycles_truncates():
    env = keepout.parallel_env(max_cycles=3)
    env.reset(seed=1)
    for _ in range(3):
        obs, rewards, terms, truncs, infos = env.step({a: 3 for a in env.agents})  # straight on
    assert env.agents == [] and all(truncs.values()) and not any(terms.values())
    assert rewards == {"attacker_0": 0.0, "defender_0": 0.0}


def test_same_seed_same_trajectory_and_different_seeds_differ():
    def run(seed):
        env = keepout.parallel_env()
        env.reset(seed=seed)
        trace = []
        while env.agents:
            obs, *_ = env.step(random_actions(env))
            trace.append(np.concatenate([obs[a] for a in obs]))
        return np.array(trace)

    a, b, c = run(11), run(11), run(12)
    assert a.shape == b.shape and np.array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)


ROOT = os.path.join(os.path.dirname(__file__), "..", "..")


@pytest.mark.parametrize("attacker, defender, config, sets, seed, trials", [
    ("random", "heuristic", None, {}, 3, 3),
    # learners learning, in teams that cooperate: the same builder as keepout play
    ("grawolf", "sarsa", "configs/team2v2.toml", {"cooperation.attacker": "share-policy"}, 4, 8),
    ("pg", "grawolf", "configs/team2v2.toml",
     {"cooperation.attacker": "share-sensation", "cooperation.defender": "share-episodes"}, 5, 8),
])
def test_matches_keepout_play_record(tmp_path, attacker, defender, config, sets, seed, trials):
    """the same seed and agents give the trajectory `keepout play --record` writes"""
    record = tmp_path / "play.jsonl"
    args = [CLI, "play", "--attacker", attacker, "--defender", defender, "--seed", str(seed),
            "--trials", str(trials), "--record", str(record)]
    if config:
        config = os.path.join(ROOT, config)
        args += ["--config", config]
    for k, v in sets.items():
        args += ["--set", f"{k}={v}"]
    subprocess.run(args, check=True, capture_output=True)
    frames, outcomes = {}, {}
    with open(record) as f:
        next(f)
        for line in f:
            row = json.loads(line)
            if "outcome" in row:
                outcomes[row["trial"]] = row
            else:
                frames[(row["trial"], row["tick"])] = row["robots"]

    env = keepout.parallel_env(config=config, **sets)
    agents = keepout.match_agents(env, attacker, defender, seed=seed)
    compared = 0
    for trial in range(trials):
        env.reset(seed=seed if trial == 0 else None)
        while env.agents:
            actions = {a: agents[a].act(env) for a in env.agents}
            env.step(actions)
            robots = frames[(trial, env.core.ticks)]
            for i, (x, y) in enumerate(env.core.positions()):
                assert (x, y) == (robots[i]["x"], robots[i]["y"]), (trial, env.core.ticks, i)
            compared += 1
        for a in agents.values():
            a.end(env)
        assert env.core.outcome == outcomes[trial]["outcome"]
        assert env.core.ticks == outcomes[trial]["ticks"]
    assert compared > 10


def test_a_cooperating_learner_is_built_with_its_team():
    env = keepout.parallel_env(config=os.path.join(ROOT, "configs/team2v2.toml"),
                               **{"cooperation.attacker": "share-policy"})
    with pytest.raises(ValueError, match="build the team with keepout.match_agents"):
        keepout.Agent(env, "grawolf", "attacker_1")
    keepout.Agent(env, "heuristic", "attacker_1")  # not a learner: nothing to join
    keepout.Agent(env, "grawolf", "defender_1")  # the defenders learn independently
    agents = keepout.match_agents(env, ["grawolf", "grawolf"], ["random", "heuristic"], seed=2)
    assert [agents[a].name for a in env.possible_agents] == ["grawolf", "grawolf", "random", "heuristic"]
    with pytest.raises(ValueError, match="plays one agent"):
        keepout.match_agents(env, ["grawolf", "random"], "random")
    with pytest.raises(ValueError, match="a list of 2 names"):
        keepout.match_agents(env, ["grawolf"], "random")
    with pytest.raises(ValueError, match="unknown agent 'nobody'"):
        keepout.match_agents(env, "grawolf", "nobody")


def test_config_overrides_and_errors(tmp_path):
    env = keepout.parallel_env(rules__time_limit_s=2.0, **{"actions.count": 5})
    assert env.config.time_limit_s == 2.0 and env.action_space("attacker_0").n == 5
    with pytest.raises(keepout.ConfigError, match=r"rules\.time_limit_s: must be a positive number"):
        keepout.parallel_env(rules__time_limit_s=-1.0)
    with pytest.raises(ValueError, match="unknown key 'nope.key'"):
        keepout.load_config(**{"nope.key": 1})
    bad = tmp_path / "bad.toml"
    bad.write_text("[rules]\ntime_limit_s = \"long\"\n")
    with pytest.raises(keepout.ConfigError, match=r"bad\.toml:2:\d+.*rules\.time_limit_s"):
        keepout.load_config(bad)
    good = tmp_path / "good.toml"
    good.write_text("[teams]\nattackers = 2\n")
    env = keepout.parallel_env(good)
    assert env.possible_agents == ["attacker_0", "attacker_1", "defender_0"]
    assert env.observation_space("attacker_0").shape == (11,)  # the team-mate's four features too
    assert env.observation_space("defender_0").shape == (7,)
    obs, _ = env.reset(seed=2)
    assert obs["attacker_0"].shape == (11,) and obs["defender_0"].shape == (7,)


def test_render_and_raw_observations():
    env = keepout.parallel_env(render_mode="rgb_array", obs_type="raw", dtype=np.float64)
    obs, _ = env.reset(seed=5)
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 5  # something is drawn
    # raw: own x, y, vx, vy; the other robot's; the ball; the time
    assert obs["attacker_0"].shape == (11,)
    pos = env.core.positions()
    assert tuple(obs["attacker_0"][:2]) == tuple(pos[0]) and tuple(obs["defender_0"][:2]) == tuple(pos[1])
    assert tuple(obs["attacker_0"][8:10]) == tuple(env.config.target_mm)
    assert keepout.parallel_env().render() is None
    state = env.state()
    assert state.shape == env.state_space.shape == (11,)


def test_continuous_actions_head_for_the_point():
    env = keepout.parallel_env(action_type="continuous")
    env.reset(seed=1)
    target = env.config.target_mm
    before = np.linalg.norm(np.array(env.core.positions()[0]) - target)
    for _ in range(5):
        env.step({"attacker_0": target, "defender_0": None})
    after = np.linalg.norm(np.array(env.core.positions()[0]) - target)
    assert after < before - 100.0


def test_continuous_keyword_is_action_type_by_pettingzoos_name():
    # continuous=, as PettingZoo's own environments and tutorials spell it
    assert keepout.parallel_env(continuous=False).action_type == "discrete"
    env = keepout.parallel_env(continuous=True)
    assert env.action_type == "continuous"
    assert env.action_space("attacker_0").shape == (2,)
    assert keepout.parallel_env(continuous=True, action_type="continuous").action_type == "continuous"
    with pytest.raises(ValueError, match="disagree"):
        keepout.parallel_env(continuous=False, action_type="continuous")
    with pytest.raises(TypeError, match="expected True"):
        keepout.parallel_env(continuous=1)
    # not taken for a config key any more
    with pytest.raises(ValueError):
        keepout.parallel_env(continuos=False)


def test_bad_actions_are_errors():
    env = keepout.parallel_env()
    env.reset(seed=1)
    with pytest.raises(ValueError):
        env.step({"attacker_0": 7, "defender_0": 0})
    with pytest.raises(ValueError):
        keepout.parallel_env(render_mode="ansi")


def test_vector_env_matches_single_envs():
    n, seed = 3, 9
    venv = keepout.vector_env(n)
    obs = venv.reset(seed=seed)
    assert obs.shape == (n, 2, 7)
    singles = [keepout.parallel_env() for _ in range(n)]
    single_obs = [env.reset(seed=keepout.derive_seed(seed, e))[0] for e, env in enumerate(singles)]
    for e in range(n):
        assert np.array_equal(obs[e], np.stack([single_obs[e][a] for a in singles[e].possible_agents]))
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(200):
        actions = rng.integers(0, 7, size=(n, 2))
        obs, rewards, term, trunc = venv.step(actions)
        assert np.all(rewards[term].sum(axis=1) == 0)  # zero-sum at the end
        assert np.all(rewards[~term] == 0)              # the report's reward: only at the end
        ended += int(term.sum())
        for e, env in enumerate(singles):  # until its first game ends, game e is single env e
            if env.agents:
                o, r, te, *_ = env.step({a: int(actions[e, i]) for i, a in enumerate(env.possible_agents)})
                if o:
                    assert np.array_equal(obs[e], np.stack([o[a] for a in env.possible_agents]))
                    assert te["attacker_0"] == term[e]
    assert ended > 0 and all(not env.agents for env in singles)
    with pytest.raises(ValueError):
        venv.step(np.zeros((n, 3)))
    with pytest.raises(ValueError):
        venv.step(np.full((n, 2), 9))


def test_vector_env_opponents_play_as_keepouts_agents_and_same_step_reset():
    """opponents={"defender": "heuristic"}: game e is a single env whose defender keepout's heuristic agent plays;
    with autoreset="same-step" the step that ends a trial observes the next trial's start"""
    n, seed = 3, 5
    venv = keepout.vector_env(n, opponents={"defender": "heuristic"}, autoreset="same-step")
    obs = venv.reset(seed=seed).copy()
    singles = [keepout.parallel_env() for _ in range(n)]
    defenders = [keepout.Agent(env, "heuristic", "defender_0") for env in singles]
    for e, env in enumerate(singles):
        o, _ = env.reset(seed=keepout.derive_seed(seed, e))
        assert np.array_equal(obs[e], np.stack([o[a] for a in env.possible_agents]))
    rng = np.random.default_rng(1)
    ends = 0
    for _ in range(150):
        actions = np.stack([rng.integers(0, 7, n), np.full(n, 99)], axis=1)  # the defender's column is ignored
        chosen = [d.act(env) for d, env in zip(defenders, singles)]
        obs, rewards, term, trunc = venv.step(actions)
        for e, env in enumerate(singles):
            o, r, te, *_ = env.step({"attacker_0": int(actions[e, 0]), "defender_0": chosen[e]})
            assert te["attacker_0"] == term[e]
            assert rewards[e, 0] == r["attacker_0"]
            if te["attacker_0"]:
                defenders[e].end(env)
                o, _ = env.reset()  # the next trial of the same stream: what same-step observed
                ends += 1
            assert np.array_equal(obs[e], np.stack([o[a] for a in env.possible_agents]))
    assert ends > 5
    with pytest.raises(ValueError, match="opponent 'grawolf' \\(robot 1\\): an opponent plays frozen"):
        keepout.vector_env(2, opponents={"defender": "grawolf"})
    with pytest.raises(ValueError, match="'goalie' is neither a role"):
        keepout.vector_env(2, opponents={"goalie": "random"})
    with pytest.raises(ValueError, match="every robot is played by an opponent"):
        keepout.vector_env(2, opponents={"attacker": "random", "defender": "random"})
    with pytest.raises(ValueError, match="autoreset 'later'"):
        keepout.vector_env(2, autoreset="later")
    with pytest.raises(RuntimeError, match="cannot read checkpoint"):
        keepout.vector_env(2, opponents={"defender": "ckpt:/nonexistent.ckpt"})


def test_obstacles_and_teams_through_the_same_api():
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env = keepout.parallel_env(os.path.join(root, "configs", "obstacles.toml"), teams__defenders=2)
    assert env.possible_agents == ["attacker_0", "defender_0", "defender_1"]
    for trial in range(5):
        env.reset(seed=trial)
        while env.agents:
            _, rewards, terms, truncs, infos = env.step(random_actions(env))
        assert all(terms.values())
        assert rewards["defender_0"] == rewards["defender_1"] == -rewards["attacker_0"]


def test_any_string_override_round_trips_through_the_config():
    """the Python config path: a string override reaches the config exactly,
    whatever it holds (quotes, backslashes, control characters, newlines that
    once set other keys on the command line, any Unicode)"""
    import tomllib

    rng = np.random.default_rng(7)
    alphabet = list("ab \"'\\=[]#.\t\n\r\x00\x01\x1f\x7f") + ["é", "\u2028", "\U0001F600", "]\nrules.time_limit_s = 1"]
    for _ in range(300):
        s = "".join(rng.choice(alphabet, size=rng.integers(0, 12)))
        cfg = keepout.load_config(**{"experiment.report_grid": s})
        dumped = tomllib.loads(cfg.dump())
        assert dumped["experiment"]["report_grid"] == s, repr(s)
        assert dumped["rules"]["time_limit_s"] == 10.0
    with pytest.raises(keepout.ConfigError, match="experiment.report_grid: not text"):  # a lone surrogate
        keepout.load_config(**{"experiment.report_grid": "\ud800"})


def test_observation_bounds_and_scales_are_the_librarys_one_spec():
    """the environments' spaces and normalisation come from the library's
    observation spec (include/keepout/observation.h), named field by field"""
    cfg = keepout.load_config(teams__attackers=2)
    spec = keepout._keepout.observation_spec(cfg, "features", 0)
    assert spec["names"][:3] == ["attacker_distance", "defender_distance", "separation"]
    assert spec["names"][7:] == ["mate_distance", "mate_angle", "mate_speed", "mate_heading"]
    env = keepout.parallel_env(config=cfg, dtype=np.float64)
    space = env.observation_space("attacker_0")
    assert np.array_equal(space.low, spec["low"]) and np.array_equal(space.high, spec["high"])
    assert env.observation_space("defender_0").shape == (7,)  # alone in its team: no team-mate's four
    raw = keepout._keepout.observation_spec(cfg, "raw", 2)
    assert raw["names"][:5] == ["self_x", "self_y", "self_vx", "self_vy", "robot0_x"] and raw["names"][-1] == "time"
    scaled = keepout.vector_env(config=cfg, num_envs=2, normalize=True)
    obs = scaled.reset(seed=3)[0]
    assert np.all(np.abs(obs) <= 1.0)
    assert np.allclose(keepout._env.observation_scale(cfg, 11), spec["scale"])
