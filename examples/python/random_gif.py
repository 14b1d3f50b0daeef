"""Random play in Keepout, drawn by keepout's renderer into an animated GIF.

    PYTHONPATH=build/release/python /usr/bin/python3 examples/python/random_gif.py --trials 2 --out random.gif
"""

import argparse

from PIL import Image

import keepout


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=2)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--out", default="random.gif")
    args = p.parse_args()

    env = keepout.parallel_env(render_mode="rgb_array")
    frames, outcomes = [], []
    for trial in range(args.trials):
        env.reset(seed=args.seed if trial == 0 else None)
        frames.append(env.render())
        while env.agents:
            _, _, _, _, infos = env.step({a: env.action_space(a).sample() for a in env.agents})
            frames.append(env.render())
        outcomes.append(infos["attacker_0"]["outcome"])
    images = [Image.fromarray(f) for f in frames]
    # one frame a decision period, shown in real time
    ms = int(1000 * env.config.decision_period_s)
    images[0].save(args.out, save_all=True, append_images=images[1:], duration=ms, loop=0)
    print(f"{len(frames)} frames, outcomes {outcomes}, written to {args.out}")


if __name__ == "__main__":
    main()
