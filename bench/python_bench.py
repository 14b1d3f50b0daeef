"""Python throughput (docs/PERFORMANCE.md): a random-action loop through
keepout.parallel_env, as PettingZoo users write it, and keepout.vector_env.

    PYTHONPATH=build/release/python /usr/bin/python3 bench/python_bench.py [SECONDS]
"""

import sys
import time

import numpy as np

import keepout


def parallel_loop(seconds):
    env = keepout.parallel_env()
    env.reset(seed=1)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(1000):
            if not env.agents:
                env.reset()
            env.step({a: env.action_space(a).sample() for a in env.agents})
            steps += 1
    return steps / (time.perf_counter() - start)


def vector_loop(seconds, num_envs=256):
    venv = keepout.vector_env(num_envs)
    venv.reset(seed=1)
    rng = np.random.default_rng(1)
    actions = rng.integers(0, venv.actions, size=(64, num_envs, venv.num_agents), dtype=np.int32)
    steps, start, i = 0, time.perf_counter(), 0
    while time.perf_counter() - start < seconds:
        venv.step(actions[i % 64])
        i += 1
        steps += num_envs * venv.num_agents
    return steps / (time.perf_counter() - start)


if __name__ == "__main__":
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 3.0
    print(f"parallel_env, random actions: {parallel_loop(seconds):,.0f} steps/s")
    print(f"vector_env (256 games): {vector_loop(seconds):,.0f} agent-steps/s")
