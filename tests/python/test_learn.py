"""The learners from Python: on a problem that is not Keepout, as keepout
agents whose checkpoints the command line reads, tiles3's indices, and the
matrix-game learners."""

import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

import keepout

CLI = os.environ.get("KEEPOUT_CLI", "keepout")
DATA = pathlib.Path(__file__).resolve().parents[1] / "data"


def corridor_episode(learner, rng, length=5, learn=True):
    """a corridor of `length` cells, start in the middle; action 0 left, 1 right,
    2 stay; +1 at the right end, -1 at the left, -0.01 a step, at most 30 steps"""
    x = length // 2
    a = learner.start([x])
    for step in range(30):
        x += (-1, 1, 0)[a]
        if x <= 0 or x >= length - 1:
            learner.end(1.0 if x >= length - 1 else -1.0)
            return x >= length - 1, step + 1
        a = learner.step(-0.01, [x])
    learner.end(0.0)
    return False, 30


@pytest.mark.parametrize("kind", ["grawolf", "pg", "sarsa"])
def test_tiled_learner_learns_a_corridor(kind):
    learner = keepout.TiledLearner(kind, actions=3, widths=[1.0], num_tilings=4, memory_size=1024, seed=3,
                                   alpha=0.5, gamma=0.95)
    rng = np.random.default_rng(0)
    for _ in range(400):
        corridor_episode(learner, rng)
    learner.frozen = True
    wins = [corridor_episode(learner, rng)[0] for _ in range(50)]
    # random play wins about half (a symmetric walk); the learned policy walks right
    assert sum(wins) >= 45, (kind, sum(wins))
    assert learner.policy([2])[1] > 0.5


def test_tiled_learner_is_seeded_and_saves(tmp_path):
    def trained(seed):
        l = keepout.TiledLearner("grawolf", actions=3, widths=[1.0], seed=seed)
        rng = np.random.default_rng(0)
        for _ in range(30):
            corridor_episode(l, rng)
        return l

    a, b, c = trained(1), trained(1), trained(2)
    assert np.array_equal(a.policy([2]), b.policy([2]))
    assert not np.array_equal(a.policy([2]), c.policy([2]))
    path = tmp_path / "l.bin"
    a.save(path)
    fresh = keepout.TiledLearner("grawolf", actions=3, widths=[1.0], seed=9)
    fresh.load(path)
    for x in range(5):
        assert np.array_equal(fresh.policy([x]), a.policy([x]))
    path.write_bytes(b"keepout-tiled-learner\n" + b"\0" * 10)
    with pytest.raises(ValueError, match="l.bin"):
        fresh.load(path)
    with pytest.raises(keepout.ConfigError, match="learner.attacker.alpha"):
        keepout.TiledLearner("grawolf", actions=3, widths=[1.0], alpha=-1.0)
    with pytest.raises(ValueError):
        keepout.TiledLearner("nope", actions=3, widths=[1.0])


def test_learner_checks_phi():
    l = keepout.Learner("sarsa", 2, 1, 4, 1)
    assert l.start(np.array([0, 1], dtype=np.uint32)) in (0, 1)
    with pytest.raises(ValueError, match="expected 2 indices"):
        l.step(0.0, np.array([0, 1, 2], dtype=np.uint32))
    with pytest.raises(ValueError, match="below params = 4"):
        l.step(0.0, np.array([0, 4], dtype=np.uint32))


def test_grawolf_attacker_against_a_python_defender_checkpoint_plays_in_the_cli(tmp_path):
    env = keepout.parallel_env()
    attacker = keepout.Agent(env, "grawolf", "attacker_0", seed=5)

    def python_defender(obs):  # a defender written in Python: the action nearest the attacker
        line = np.array(env.core.action_line(1))
        attacker_pos = np.array(env.core.positions()[0])
        return int(np.argmin(np.linalg.norm(line - attacker_pos, axis=1)))

    wins = 0
    for trial in range(30):
        obs, _ = env.reset(seed=5 if trial == 0 else None)
        while env.agents:
            obs, rewards, terms, truncs, infos = env.step(
                {"attacker_0": attacker.act(env), "defender_0": python_defender(obs)})
        attacker.end(env)
        wins += rewards["attacker_0"] > 0
    ckpt = tmp_path / "attacker.ckpt"
    assert attacker.save(ckpt)
    out = subprocess.run([CLI, "play", "--attacker", f"ckpt:{ckpt}", "--defender", "random", "--trials", "5",
                          "--json"], check=True, capture_output=True, text=True)
    assert json.loads(out.stdout)["trials"] == 5
    # and it loads back into Python, frozen
    again = keepout.Agent(env, f"ckpt:{ckpt}", "attacker_0", learning=False)
    env.reset(seed=1)
    assert again.act(env) in range(7)
    assert again.last_policy() is not None and abs(sum(again.last_policy()) - 1.0) < 1e-12


def test_tiles_are_tiles3s():
    sets = json.loads((DATA / "tiles3_vectors.json").read_text())["sets"]
    checked = 0
    for name, s in sets.items():
        iht = keepout.IndexHashTable(s["iht_size"])
        for v in s["vectors"]:
            if s["call"].startswith("tileswrap"):
                got = keepout.tiles_wrap(iht, s["numtilings"], v["floats"], s["wrapwidths"], v["ints"])
            else:
                got = keepout.tiles(iht, s["numtilings"], v["floats"], v["ints"])
            assert got == v["tiles"], name
            checked += 1
    assert checked > 100
    # the object: the same indices, call for call
    s = sets["random_8til_2f_1i"]
    coder = keepout.TileCoder(s["numtilings"], s["iht_size"])
    for v in s["vectors"]:
        assert coder.tiles(v["floats"], v["ints"]) == v["tiles"]
    assert coder.count == len({t for v in s["vectors"] for t in v["tiles"]})
    hashed = keepout.TileCoder(8, 1024, hashed=True)
    assert hashed.tiles([0.3, 1.7], [2]) == hashed.tiles([0.3, 1.7], [2]) and hashed.count is None
    assert all(0 <= t < 1024 for t in hashed.tiles([0.3, 1.7], [2]))


def test_matrix_learners_reach_the_equilibrium_of_the_prisoners_dilemma():
    # they start uniform; the equilibrium is pure (both defect)
    rows, cols, row_pay, col_pay, row_nash, col_nash = keepout.matrix_payoffs("prisoners-dilemma")
    row = keepout.MatrixLearner("wolf-phc", "prisoners-dilemma", True, 1)
    col = keepout.MatrixLearner("wolf-phc", "prisoners-dilemma", False, 2)
    R = np.array(row_pay).reshape(rows, cols)
    C = np.array(col_pay).reshape(rows, cols)
    for _ in range(50000):
        a, b = row.choose(), col.choose()
        p, q = np.array(row.policy()), np.array(col.policy())
        row.learn(a, R[a, b], list(R @ q))
        col.learn(b, C[a, b], list(C.T @ p))
    assert np.linalg.norm(np.array(row.policy()) - row_nash) < 0.1
    assert np.linalg.norm(np.array(col.policy()) - col_nash) < 0.1


@pytest.mark.parametrize("policy", ["sample", "greedy"])
def test_play_frozen_freezes_a_fresh_learner(policy):
    """play_frozen (keepout.deep.evaluate's evaluation) plays every learner
    frozen, a fresh one too: a fresh GraWoLF's policy is uniform (and greedy
    over its all-equal preferences picks among them all), so frozen it plays
    the very games `random` plays from the same seed. A fresh learner left
    learning (the bug of issue 46) moves away from them after its first trial."""
    cfg = keepout.load_config()
    fresh = keepout._keepout.play_frozen(cfg, "grawolf", "random", 600, 7, policy)
    floor = keepout._keepout.play_frozen(cfg, "random", "random", 600, 7, policy)
    assert fresh == floor
    # the defender's side too
    fresh = keepout._keepout.play_frozen(cfg, "random", "sarsa", 600, 7, policy)
    floor = keepout._keepout.play_frozen(cfg, "random", "random", 600, 7, policy)
    assert fresh == floor


def test_a_session_log_is_read_as_keepout_fit_reads_it(tmp_path):
    """the session record (include/keepout/session_log.h) from Python: the
    decisions and trials of a robot log, other events passed over, a
    malformed record named by file and line"""
    log = tmp_path / "session.jsonl"
    log.write_text(
        '{"event": "calibrated", "t": 0.4, "frames": 12, "by": "markers"}\n'
        '{"event": "decision", "trial": 1, "t": 0.0, "robots": [{"marker": 10, "role": "attacker", "pos": [100.0, 200.0],'
        ' "vel": [0.0, 0.0], "heading": 0.5, "action": 3, "nav": [400.0, 300.0], "ref": [101.0, 200.0],'
        ' "impeded": false}]}\n'
        '{"event": "trial", "trial": 1, "outcome": "attacker_wins", "duration_s": 1.5, "decisions": 15}\n')
    records = keepout._keepout.read_session_log(str(log))
    assert [r["event"] for r in records] == ["decision", "trial"]
    robot = records[0]["robots"][0]
    assert robot["marker"] == 10 and robot["role"] == "attacker" and robot["pos"] == (100.0, 200.0)
    assert robot["heading"] == 0.5 and robot["ref"] == (101.0, 200.0)
    assert records[1]["outcome"] == "attacker_wins" and records[1]["decisions"] == 15
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"event": "decision", "trial": 1, "t": 0, "robots": [{"role": "pilot", "pos": [0, 0], "vel": [0, 0]}]}\n')
    with pytest.raises(ValueError, match=r"bad.jsonl:1: robots\[0\].role"):
        keepout._keepout.read_session_log(str(bad))
