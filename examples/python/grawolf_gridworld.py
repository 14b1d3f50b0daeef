"""GraWoLF (keepout.TiledLearner) on an environment that is not Keepout: a
continuous 2-D room, start at the left, goal at the right behind a wall with
a gap at the top. Actions: up, down, left, right (0.1 a step, with noise).
Prints the share of episodes that reach the goal, per block, beside random play's.

    PYTHONPATH=build/release/python /usr/bin/python3 examples/python/grawolf_gridworld.py --episodes 600
"""

import argparse

import numpy as np

import keepout

MOVES = np.array([[0, 1], [0, -1], [-1, 0], [1, 0]]) * 0.1


def episode(rng, act, learn=None, steps=60):
    """one episode; act(x) -> first action, learn(reward, x) -> next action"""
    x = np.array([0.1, 0.5])
    a = act(x)
    for _ in range(steps):
        nxt = np.clip(x + MOVES[a] + rng.normal(0, 0.01, 2), 0, 1)
        if 0.45 < nxt[0] < 0.55 and nxt[1] < 0.75:  # the wall, with a gap above 0.75
            nxt = x
        x = nxt
        if x[0] > 0.9 and 0.4 < x[1] < 0.6:
            return True, 1.0
        a = learn(-0.01, x) if learn else act(x)
    return False, 0.0


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=600)
    p.add_argument("--block", type=int, default=100)
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args()

    rng = np.random.default_rng(args.seed)
    random_wins = sum(episode(rng, lambda x: int(rng.integers(4)))[0] for _ in range(args.block))
    print(f"random play reaches the goal in {random_wins / args.block:.2f} of {args.block} episodes")
    learner = keepout.TiledLearner("grawolf", actions=4, widths=[0.2, 0.2], num_tilings=8, memory_size=1 << 14,
                                   seed=args.seed, gamma=0.98, alpha=0.2)
    reached = 0
    for e in range(args.episodes):
        won, final = episode(rng, learner.start, learner.step)
        learner.end(final)
        reached += won
        if (e + 1) % args.block == 0:
            print(f"episodes {e + 2 - args.block}-{e + 1}: GraWoLF reaches the goal in {reached / args.block:.2f}")
            reached = 0


if __name__ == "__main__":
    main()
