"""The Python API as strict as the command line (issue 30): every action,
argument and call order checked, errors that name what is wrong, no crash
from threads; and a property test of random call sequences (Hypothesis)."""

import math
import threading

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import keepout


# --- actions -------------------------------------------------------------------

@pytest.mark.parametrize("bad, error, words", [
    (2.9, TypeError, "is a float; expected an action index"),
    ("3", TypeError, "is a str"),
    (True, TypeError, "is a bool"),
    (np.float32(1.5), TypeError, "is a float32"),
    (-1, ValueError, "-1 is out of range"),
    (7, ValueError, "7 is out of range; expected an action index in [0, 7)"),
    (2 ** 32 + 3, ValueError, "is out of range"),
])
def test_discrete_actions_are_checked_never_truncated(bad, error, words):
    env = keepout.parallel_env()
    env.reset(seed=1)
    before = env.state().copy()
    with pytest.raises(error) as e:
        env.step({"attacker_0": bad, "defender_0": 0})
    assert "actions['attacker_0']" in str(e.value) and words in str(e.value)
    assert np.array_equal(env.state(), before)  # nothing was stepped
    env.step({"attacker_0": np.int64(3), "defender_0": 0})  # a numpy integer is an integer


def test_unknown_agents_are_named():
    env = keepout.parallel_env()
    env.reset(seed=1)
    with pytest.raises(ValueError, match="unknown agent 'atacker_0'; the agents are attacker_0, defender_0"):
        env.step({"atacker_0": 1, "defender_0": 0})
    with pytest.raises(TypeError, match="expected a dict"):
        env.step([1, 0])


@pytest.mark.parametrize("point, words", [
    ((math.inf, 100.0), "is not finite"),
    ((math.nan, 100.0), "is not finite"),
    ((1e300, 100.0), "is off the arena"),
    ((-1.0, 100.0), "is off the arena"),
    ((1.0,), "expected a navigation point (x, y)"),
    (("a", 2.0), "two numbers"),
    (5, "expected a navigation point"),
])
def test_continuous_actions_are_points_of_the_arena(point, words):
    env = keepout.parallel_env(action_type="continuous")
    env.reset(seed=1)
    with pytest.raises((TypeError, ValueError)) as e:
        env.step({"attacker_0": point})
    assert words in str(e.value) and "attacker_0" in str(e.value)
    # the state stays finite, and play goes on
    assert np.all(np.isfinite(env.state()))
    env.step({"attacker_0": (100.0, 100.0)})
    # the core refuses them too (the last line of defence)
    with pytest.raises(ValueError, match="expected a point of the arena"):
        env.core.step([-2, -1], [(math.inf, 0.0), (0.0, 0.0)])


def test_vector_actions_are_integers_in_range():
    venv = keepout.vector_env(2)
    venv.reset(seed=1)
    with pytest.raises(TypeError, match="an array of float64; expected integers"):
        venv.step(np.full((2, 2), np.nan))
    with pytest.raises(ValueError, match=r"actions\[1, 0\]: 4294967299 is out of range"):
        venv.step(np.array([[0, 0], [2 ** 32 + 3, 0]], dtype=np.int64))
    with pytest.raises(ValueError, match="-2 is out of range"):
        venv.step(np.array([[0, -2], [0, 0]]))
    venv.step(np.array([[0, -1], [6, 0]], dtype=np.int8))
    venv.step(np.array([[0, 1], [6, 0]], dtype=np.uint64))


# --- arguments -----------------------------------------------------------------

@pytest.mark.parametrize("call, words", [
    (lambda: keepout.parallel_env().reset(seed=-1), "seed: -1 is out of range; expected an integer in [0, 18446744073709551615]"),
    (lambda: keepout.parallel_env().reset(seed=2 ** 70), "seed: 1180591620717411303424 is out of range"),
    (lambda: keepout.parallel_env().reset(seed=1.5), "seed: 1.5 is a float"),
    (lambda: keepout.parallel_env(max_cycles=2 ** 40), "max_cycles: 1099511627776 is out of range"),
    (lambda: keepout.vector_env(2).reset(-1), "seed: -1 is out of range"),
    (lambda: keepout.vector_env(0), "num_envs: 0 is out of range"),
    (lambda: keepout.TiledLearner("grawolf", 3, [1.0], memory_size=2 ** 40), "memory_size: 1099511627776 is out of range"),
    (lambda: keepout.TiledLearner("grawolf", 3, [1.0], seed=-3), "seed: -3 is out of range"),
    (lambda: keepout.Learner("sarsa", 2, 1, 2 ** 40, 1), "params: 1099511627776 is out of range"),
    (lambda: keepout.Learner("sarsa", 2, 1, 64, -1), "seed: -1 is out of range"),
    (lambda: keepout.derive_seed(-1, 0), "seed: -1 is out of range"),
    (lambda: keepout.IndexHashTable(2 ** 33), "size: 8589934592 is out of range"),
])
def test_arguments_out_of_range_are_named(call, words):
    with pytest.raises((TypeError, ValueError)) as e:
        call()
    assert words in str(e.value)
    assert "incompatible function arguments" not in str(e.value)
    assert len(str(e.value)) < 300  # never the whole array


def test_sizes_that_cannot_fit_are_refused_up_front():
    with pytest.raises(ValueError, match=r"num_envs 1000000000 \(\d+ bytes a game\) would need [\d.]+ GiB of memory"):
        keepout.vector_env(10 ** 9)
    with pytest.raises(ValueError, match=r"IndexHashTable\(4000000000\) would need"):
        keepout.IndexHashTable(4_000_000_000)


# --- call order ----------------------------------------------------------------

def test_an_unreset_env_is_not_read():
    env = keepout.parallel_env(render_mode="rgb_array")
    for call in (env.render, env.state, lambda: env.core.observations()):
        with pytest.raises(RuntimeError, match="has not been reset; call reset"):
            call()
    agent = keepout.Agent(env, "heuristic", "attacker_0")
    with pytest.raises(RuntimeError, match="has not been reset"):
        agent.act(env)
    with pytest.raises(RuntimeError, match="has not been reset"):
        keepout.vector_env(2)._env.step(np.zeros((2, 2), np.int32), np.zeros((2, 2, 7)), np.zeros((2, 2)),
                                        np.zeros(2, bool), np.zeros(2, bool))
    env.reset(seed=1)
    assert env.render().shape[2] == 3


@pytest.mark.parametrize("kind", ["grawolf", "pg", "sarsa"])
def test_learners_used_out_of_order_are_errors_not_crashes(kind):
    tl = keepout.TiledLearner(kind, 3, [1.0], memory_size=1024)
    with pytest.raises(RuntimeError, match="no episode under way"):
        tl.step(0.0, [0.5])
    with pytest.raises(RuntimeError, match="no episode under way"):
        tl.end(1.0)
    tl.start([0.5])
    tl.step(0.0, [0.6])
    tl.end(1.0)
    with pytest.raises(RuntimeError, match="no episode under way"):
        tl.step(0.0, [0.5])
    with pytest.raises(ValueError, match="not finite"):
        tl.start([math.nan])
    raw = keepout.Learner(kind, 2, 1, 64, 1)
    with pytest.raises(RuntimeError, match="no episode under way"):
        raw.step(0.0, np.array([0, 1], np.uint32))
    raw.start(np.array([0, 1], np.uint32))
    with pytest.raises(ValueError, match="reward nan: not finite"):
        raw.step(math.nan, np.array([0, 1], np.uint32))
    assert raw.in_episode


def test_agent_joining_a_trial_under_way_starts_it():
    env = keepout.parallel_env()
    env.reset(seed=3)
    env.step({"attacker_0": 0, "defender_0": 0})
    late = keepout.Agent(env, "grawolf", "attacker_0", seed=2)
    a = late.act(env)  # its first decision: a start, not a step of an episode it never began
    assert 0 <= a < env.config.actions


# --- threads -------------------------------------------------------------------

def _hammer(step, threads=4, rounds=300):
    errors, crashed = [], []

    def run():
        for _ in range(rounds):
            try:
                step()
            except RuntimeError as e:
                errors.append(str(e))
            except Exception as e:  # anything else is a defect
                crashed.append(repr(e))

    ts = [threading.Thread(target=run) for _ in range(threads)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    return errors, crashed


def test_one_vector_env_from_many_threads_is_an_error_not_a_crash():
    venv = keepout.vector_env(64, config=None)
    venv.reset(seed=1)
    actions = np.zeros((64, 2), np.int32)
    errors, crashed = _hammer(lambda: venv.step(actions))
    assert not crashed
    assert all("in use by another thread" in e for e in errors)
    venv.step(actions)  # and it is still sound


def test_one_parallel_env_from_many_threads_is_an_error_not_a_crash():
    env = keepout.parallel_env()
    env.reset(seed=1)

    def step():
        if not env.agents:
            env.reset()
        env.step({"attacker_0": 1, "defender_0": 2})

    errors, crashed = _hammer(step)
    assert not crashed, crashed
    assert all("in use by another thread" in e or "no agents in play" in e or "trial is over" in e for e in errors)


# --- property test: random call sequences ---------------------------------------

_values = st.one_of(st.none(), st.booleans(), st.integers(-2 ** 70, 2 ** 70), st.floats(allow_nan=True),
                    st.text(max_size=5), st.tuples(st.floats(), st.floats()), st.lists(st.integers(-3, 9), max_size=3))
_calls = st.lists(st.tuples(st.sampled_from(["reset", "step", "step_dict", "state", "render", "act", "end", "core_step",
                                              "observations", "learner_start", "learner_step", "learner_end"]),
                            _values, _values), max_size=25)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(calls=_calls, continuous=st.booleans())
def test_random_call_sequences_raise_python_errors_with_messages(calls, continuous):
    env = keepout.parallel_env(render_mode="rgb_array", action_type="continuous" if continuous else "discrete")
    agent = keepout.Agent(env, "grawolf", "attacker_0", seed=1)
    learner = keepout.TiledLearner("grawolf", 3, [1.0, 1.0], memory_size=256)
    for name, a, b in calls:
        try:
            if name == "reset":
                env.reset(seed=a)
            elif name == "step":
                env.step({"attacker_0": a, "defender_0": b})
            elif name == "step_dict":
                env.step({a if isinstance(a, str) else "attacker_0": b})
            elif name == "state":
                env.state()
            elif name == "render":
                env.render()
            elif name == "act":
                agent.act(env)
            elif name == "end":
                agent.end(env)
            elif name == "core_step":
                env.core.step([a if isinstance(a, int) and abs(a) < 2 ** 31 else 0, -1])
            elif name == "observations":
                env.core.observations()
            elif name == "learner_start":
                learner.start([a, b])
            elif name == "learner_step":
                learner.step(a, [b, 0.5])
            elif name == "learner_end":
                learner.end(a)
        except (TypeError, ValueError, RuntimeError, OverflowError, IndexError, KeyError) as e:
            assert str(e), f"{name}({a!r}, {b!r}) raised {type(e).__name__} without a message"
        # whatever happened, the world is never left in a state of NaN
        try:
            assert np.all(np.isfinite(env.state()))
        except RuntimeError:
            pass  # not reset yet


def test_an_integer_past_64_bits_is_called_so():
    with pytest.raises(keepout.ConfigError, match="tiles.memory_size: 1180591620717411303424 is an integer past 64 bits"):
        keepout.parallel_env(tiles__memory_size=2 ** 70)
