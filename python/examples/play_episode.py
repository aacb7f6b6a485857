"""Play one shipped test episode with the shipped baseline through the Gymnasium
environment and save what the agent saw as a GIF.

    python3 python/examples/play_episode.py --episode 753 --out episode.gif
"""

import argparse

import numpy as np
from PIL import Image

import navmem


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--episode", type=int, default=753)
    p.add_argument("--agent", default="baseline", choices=["baseline", "random"])
    p.add_argument("--seed", type=int, default=0, help="evaluation seed (as navmem eval)")
    p.add_argument("--out", default="episode.gif")
    args = p.parse_args()

    # Features for the agent, RGB for the pictures.
    env = navmem.ObjectNavEnv(split="test", observation="features+rgb", image_size=(256, 256))
    agent = navmem.Agent(args.agent)
    obs, info = env.reset(options={"episode": args.episode})
    agent.reset(info["target"], navmem.episode_seed(args.seed, args.episode))
    frames, actions, step, ok = [obs["rgb"]], [], 0, True
    while True:
        a = agent.act(obs, step, ok)
        obs, _, terminated, truncated, info = env.step(a)
        frames.append(obs["rgb"])
        actions.append(navmem.ACTIONS[a])
        step, ok = step + 1, info["last_action_success"]
        if terminated or truncated:
            break
    images = [Image.fromarray(np.asarray(f)) for f in frames]
    images[0].save(args.out, save_all=True, append_images=images[1:], duration=400, loop=0)
    verdict = "SUCCESS" if info["success"] else "failure"
    print(f"{info['scene']}: the {args.agent} agent looks for a {info['target']}")
    print(f"{verdict} after {len(actions)} actions (optimal {info['optimal_length']}, "
          f"SPL {info['spl']:.2f}): {' '.join(actions)}")
    print(f"frames: {args.out}")


if __name__ == "__main__":
    main()
