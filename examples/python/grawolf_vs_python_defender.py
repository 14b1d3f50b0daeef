"""A GraWoLF attacker (keepout's learner) trained against a defender written
in Python, which heads for the action point nearest the attacker. Prints the
attacker's win fraction per block with its 95% Wilson interval, and saves a
checkpoint that `keepout play --attacker ckpt:PATH` plays.

    PYTHONPATH=build/release/python /usr/bin/python3 examples/python/grawolf_vs_python_defender.py \
        --trials 20000 --block 2000 --save attacker.ckpt
"""

import argparse
import math

import numpy as np

import keepout


def wilson(wins, n, z=1.959964):
    if n == 0:
        return 0.0, 1.0
    p = wins / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


def chase(env):
    """the defender's action: the point of its action line nearest the attacker"""
    line = np.array(env.core.action_line(1))
    attacker = np.array(env.core.positions()[0])
    return int(np.argmin(np.linalg.norm(line - attacker, axis=1)))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=20000)
    p.add_argument("--block", type=int, default=2000)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--save", default=None, help="write the attacker's checkpoint here")
    args = p.parse_args()

    env = keepout.parallel_env()
    # the floor: a random attacker against the same defender, over one block
    floor = keepout.Agent(env, "random", "attacker_0", seed=keepout.derive_seed(args.seed, 3))
    wins = 0
    for trial in range(args.block):
        env.reset(seed=keepout.derive_seed(args.seed, 4) if trial == 0 else None)
        while env.agents:
            _, rewards, _, _, _ = env.step({"attacker_0": floor.act(env), "defender_0": chase(env)})
        wins += rewards["attacker_0"] > 0
    lo, hi = wilson(wins, args.block)
    print(f"random attacker v the Python defender: wins {wins / args.block:.3f} (95% CI {lo:.3f}-{hi:.3f}), "
          f"{args.block} trials")

    attacker = keepout.Agent(env, "grawolf", "attacker_0", seed=keepout.derive_seed(args.seed, 1))
    wins = 0
    print(f"GraWoLF attacker v the Python defender, seed {args.seed}")
    for trial in range(args.trials):
        env.reset(seed=args.seed if trial == 0 else None)
        while env.agents:
            _, rewards, _, _, _ = env.step({"attacker_0": attacker.act(env), "defender_0": chase(env)})
        attacker.end(env)
        wins += rewards["attacker_0"] > 0
        if (trial + 1) % args.block == 0:
            lo, hi = wilson(wins, args.block)
            print(f"trials {trial + 2 - args.block}-{trial + 1}: attacker wins {wins / args.block:.3f} "
                  f"(95% CI {lo:.3f}-{hi:.3f})")
            wins = 0
    if args.save:
        attacker.save(args.save)
        print(f"checkpoint written to {args.save}")


if __name__ == "__main__":
    main()
