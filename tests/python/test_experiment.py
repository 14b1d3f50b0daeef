"""A Python learner in keepout's experiments: keepout.experiment.run and
keepout experiment --agent, with the same plan, protocols, frozen evaluation,
results database and resume as keepout's own learners."""

import json
import os
import sqlite3
import subprocess
import sys
import textwrap

import pytest

import keepout
import keepout.experiment

CLI = os.environ.get("KEEPOUT_CLI")
ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")
TABLE1 = os.path.join(ROOT, "configs", "table1.toml")

REINFORCE = textwrap.dedent('''
    import numpy as np

    CALLS = {"start": 0, "step": 0, "end": 0, "policy": 0}


    class Reinforce:
        """a softmax over a linear score of the scaled features, REINFORCE at each trial's end"""

        def __init__(self, info):
            self.k = info["actions"]
            self.scale = np.asarray(info["observation_scale"])
            self.w = np.zeros((self.k, len(self.scale) + 1))
            self.rng = np.random.default_rng(info["seed"])
            self.trace = []

        def _p(self, obs):
            x = np.append(np.asarray(obs) / self.scale, 1.0)
            z = self.w @ x
            e = np.exp(z - z.max())
            return x, e / e.sum()

        def policy(self, obs):
            CALLS["policy"] += 1
            return self._p(obs)[1]

        def _act(self, obs):
            x, p = self._p(obs)
            a = int(self.rng.choice(self.k, p=p))
            self.trace.append((x, p, a))
            return a

        def start(self, obs):
            CALLS["start"] += 1
            self.trace = []
            return self._act(obs)

        def step(self, reward, obs):
            CALLS["step"] += 1
            return self._act(obs)

        def end(self, reward, obs):
            CALLS["end"] += 1
            for x, p, a in self.trace:
                g = -p
                g[a] += 1
                self.w += 0.05 * reward * np.outer(g, x)


    def make(info):
        assert info["role"] in ("attacker", "defender") and info["actions"] == 7
        return Reinforce(info)
''')

SETS = ['experiment.pairings=["mine:random", "grawolf:random"]', "experiment.report_attacker_wins=[]",
        'experiment.protocols=["train-eval"]', "experiment.quick_seeds=2", "experiment.quick_train_trials=60",
        "experiment.quick_eval_trials=40", "experiment.block=20"]


@pytest.fixture
def mine(tmp_path, monkeypatch):
    (tmp_path / "reinforce_learner.py").write_text(REINFORCE)
    monkeypatch.syspath_prepend(str(tmp_path))
    import importlib

    import reinforce_learner

    importlib.reload(reinforce_learner)
    return reinforce_learner


def _rows(db):
    with sqlite3.connect(f"file:{db}?mode=ro", uri=True) as c:
        tables = {r[0] for r in c.execute("select name from sqlite_master where type='table'")}
        assert "runs" in tables and "cells" in tables
        cells = c.execute("select * from cells").fetchall()
        runs = c.execute("select * from runs").fetchall()
    return cells, runs


def test_a_python_reinforce_learner_runs_through_a_two_cell_experiment(tmp_path, mine, capfd):
    db = tmp_path / "r.db"
    out = keepout.experiment.run(TABLE1, {"mine": mine.make}, quick=True, sets=SETS, db=db)
    cells = out["cells"]
    # table1's sweep of learner.attacker.alpha makes two grid points: 2 pairings x 2 points
    assert [(c["attacker"], c["defender"]) for c in cells] == [("mine", "random"), ("grawolf", "random")] * 2
    for c in cells:
        assert c["protocol"] == "train-eval" and c["runs"] == 2 and c["trials"] == 2 * 40
        assert 0.0 <= c["attacker_win_mean"] <= 1.0
        lo, hi = c["attacker_win_ci95"]
        assert lo <= c["attacker_win_mean"] <= hi
        # the frozen learners under the other evaluation policy, for a Python learner as for grawolf
        assert c["other_evaluation"] == "greedy" and 0.0 <= c["other_attacker_win_mean"] <= 1.0
    printed = capfd.readouterr().out
    assert "mine" in printed and "attacker wins" in printed
    # 8 runs; frozen, the learner was asked only for its policy: 2 x 2 x 2 x (40 + 40) trials played frozen
    calls = mine.CALLS
    assert calls["end"] == 2 * 2 * 60 and calls["policy"] > 0
    assert calls["start"] == 2 * 2 * 60
    cells_rows, runs_rows = _rows(db)
    assert len(cells_rows) == 4 and len(runs_rows) == 8


def test_the_same_seeds_the_same_results_whatever_the_threads_and_resume_keeps_the_runs(tmp_path, mine, capfd):
    one = keepout.experiment.run(TABLE1, {"mine": mine.make}, quick=True, sets=SETS, db=tmp_path / "a.db")
    two = keepout.experiment.run(TABLE1, {"mine": mine.make}, quick=True, sets=SETS, db=tmp_path / "b.db", threads=2)
    assert one["cells"] == two["cells"]
    before = dict(mine.CALLS)
    again = keepout.experiment.run(TABLE1, {"mine": mine.make}, quick=True, sets=SETS, db=tmp_path / "a.db",
                                   resume=True)
    assert again["cells"] == one["cells"] and mine.CALLS == before  # nothing played again
    assert "8 of the 8 runs are finished and kept" in capfd.readouterr().out


def test_a_learner_that_fails_or_answers_wrong_is_a_clear_error(tmp_path, mine):
    class Bad:
        def start(self, obs):
            return 9

        def step(self, reward, obs):
            return 0

        def end(self, reward, obs):
            pass

    with pytest.raises(RuntimeError, match=r"agent 'bad': start\(\): .*expected an action index in \[0, 7\)"):
        keepout.experiment.run(TABLE1, {"bad": lambda info: Bad()}, quick=True, db=tmp_path / "x.db",
                               sets=[s.replace("mine", "bad") for s in SETS])
    with pytest.raises(ValueError, match="one of keepout's own agents"):
        keepout.experiment.run(TABLE1, {"grawolf": mine.make}, quick=True, db=tmp_path / "y.db", sets=SETS)
    with pytest.raises(ValueError, match="unknown agent 'mine'"):
        keepout.experiment.run(TABLE1, {}, quick=True, db=tmp_path / "z.db", sets=SETS)
    with pytest.raises(RuntimeError, match="has no start"):
        keepout.experiment.run(TABLE1, {"mine": lambda info: object()}, quick=True, db=tmp_path / "w.db", sets=SETS)


@pytest.mark.skipif(not CLI, reason="KEEPOUT_CLI is not set")
def test_keepout_experiment_agent_runs_it_through_python(tmp_path):
    (tmp_path / "reinforce_learner.py").write_text(REINFORCE)
    db = tmp_path / "cli.db"
    r = subprocess.run([CLI, "experiment", TABLE1, "--agent", "mine=reinforce_learner:make", "--quick", "--json",
                        "--db", str(db)] + sum((["--set", s] for s in SETS), []),
                       capture_output=True, text=True, cwd=tmp_path,
                       env=dict(os.environ, KEEPOUT_PYTHON_EXECUTABLE=sys.executable))
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["db"] == str(db) and [c["attacker"] for c in out["cells"]] == ["mine", "grawolf"] * 2
    # the same numbers as in-process
    r2 = subprocess.run([CLI, "experiment", TABLE1, "--agent", "mine=reinforce_learner.py:make", "--quick",
                         "--db", str(tmp_path / "none.db"), "--slurm"], capture_output=True, text=True, cwd=tmp_path,
                        env=dict(os.environ, KEEPOUT_PYTHON_EXECUTABLE=sys.executable))
    assert r2.returncode == 2 and "--slurm with --agent" in r2.stderr
    r3 = subprocess.run([CLI, "experiment", TABLE1, "--agent", "mine=no_such_module:make", "--quick"],
                        capture_output=True, text=True, cwd=tmp_path, env=dict(os.environ, KEEPOUT_PYTHON_EXECUTABLE=sys.executable))
    assert r3.returncode == 2 and "no_such_module" in r3.stderr


INTERRUPTS = textwrap.dedent('''
    import os
    import signal

    ENDS = [0]


    class Still:
        def start(self, obs):
            return -1

        def step(self, reward, obs):
            return -1

        def end(self, reward, obs):
            ENDS[0] += 1
            if ENDS[0] == 3 * 150 + 10:  # ten trials into the fourth run: Ctrl-C
                os.kill(os.getpid(), signal.SIGINT)

        def policy(self, obs):
            return [1.0] * 7


    def make(info):
        return Still()
''')


@pytest.mark.skipif(not CLI, reason="KEEPOUT_CLI is not set")
def test_ctrl_c_stops_the_experiment_and_keeps_the_runs_finished(tmp_path):
    (tmp_path / "interrupts.py").write_text(INTERRUPTS)
    db = tmp_path / "i.db"
    sets = ['experiment.pairings=["mine:random"]', "experiment.report_attacker_wins=[]",
            'experiment.protocols=["online"]', "experiment.quick_seeds=4"]
    args = [CLI, "experiment", TABLE1, "--agent", "mine=interrupts.py:make", "--quick", "--db", str(db),
            "--threads", "1"] + sum((["--set", s] for s in sets), [])
    env = dict(os.environ, KEEPOUT_PYTHON_EXECUTABLE=sys.executable)
    r = subprocess.run(args, capture_output=True, text=True, cwd=tmp_path, env=env)
    assert r.returncode == 130, r.stderr
    assert "interrupted" in r.stderr and "runs finished are kept" in r.stderr
    _, runs = _rows(db)
    assert len(runs) == 3  # the three runs played before the signal; the fourth given up
    r = subprocess.run(args + ["--resume"], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert "3 of the 8 runs are finished and kept; 5 to run" in r.stdout, r.stdout + r.stderr


def test_keepout_deep_learners_are_such_learners(tmp_path):
    pytest.importorskip("torch")
    from keepout import deep

    sets = ['experiment.pairings=["dqn:random", "ppo:grawolf"]', "experiment.report_attacker_wins=[]",
            'experiment.protocols=["train-eval"]', "experiment.quick_seeds=1", "experiment.quick_train_trials=30",
            "experiment.quick_eval_trials=20"]
    agents = {"dqn": deep.agent("dqn", learning_starts=50), "ppo": deep.agent("ppo", num_steps=32)}
    one = keepout.experiment.run(TABLE1, agents, quick=True, sets=sets, db=tmp_path / "d1.db")
    two = keepout.experiment.run(TABLE1, agents, quick=True, sets=sets, db=tmp_path / "d2.db", threads=2)
    assert one["cells"] == two["cells"]  # seeded by the robot's seed, whatever runs beside it
    assert [c["attacker"] for c in one["cells"]] == ["dqn", "ppo"] * 2
    assert all(c["trials"] == 20 and "other_attacker_win_mean" in c for c in one["cells"])
    # "dqn" and "ppo" need no factory: keepout.deep's at their defaults, the same learner as deep.dqn_agent
    by_default = keepout.experiment.run(TABLE1, None, quick=True, sets=[s.replace('"ppo:grawolf"', '"dqn:grawolf"')
                                                                          for s in sets], db=tmp_path / "d3.db")
    explicit = keepout.experiment.run(TABLE1, {"dqn": deep.dqn_agent}, quick=True,
                                      sets=[s.replace('"ppo:grawolf"', '"dqn:grawolf"') for s in sets],
                                      db=tmp_path / "d4.db")
    assert by_default["cells"] == explicit["cells"]
