"""A2C on navmem's vector environment in one file (CleanRL's style): an actor-critic MLP
over the view's features and the target's embedding, n-step returns, 16 episodes stepped
together in Rust. A starting point for your own method, not the paper's agent (that one is
an LSTM policy trained by `navmem train baseline`).

    python3 python/examples/a2c_torch.py --frames 300000 --curve a2c_curve.csv
"""

import argparse
import csv
import time

import numpy as np
import torch
import torch.nn as nn

from navmem.vector import ObjectNavVectorEnv


class ActorCritic(nn.Module):
    def __init__(self, feature_shape, embed_dim, actions=6, hidden=256):
        super().__init__()
        c, h, w = feature_shape
        self.view = nn.Sequential(nn.Conv2d(c, 32, 1), nn.ReLU(), nn.Flatten())
        self.body = nn.Sequential(nn.Linear(32 * h * w + embed_dim + actions, hidden), nn.ReLU(),
                                  nn.Linear(hidden, hidden), nn.ReLU())
        self.pi = nn.Linear(hidden, actions)
        self.v = nn.Linear(hidden, 1)

    def forward(self, features, target, last_action):
        x = torch.cat([self.view(features), target, last_action], dim=1)
        x = self.body(x)
        return self.pi(x), self.v(x).squeeze(1)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--frames", type=int, default=300_000)
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--steps", type=int, default=20, help="rollout length per update")
    p.add_argument("--lr", type=float, default=7e-4)
    p.add_argument("--gamma", type=float, default=0.99)
    p.add_argument("--entropy", type=float, default=0.01)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--curve", default=None, help="write the learning curve (CSV) here")
    args = p.parse_args()
    torch.manual_seed(args.seed)
    torch.set_num_threads(1)  # the environment's Rust threads use the other cores

    # SAVN's training episodes: 30 steps.
    env = ObjectNavVectorEnv(num_envs=args.num_envs, split="train", max_steps=30)
    model = ActorCritic(env.single_observation_space["features"].shape,
                        env.single_observation_space["target_embedding"].shape[0])
    opt = torch.optim.Adam(model.parameters(), lr=args.lr)
    n = args.num_envs
    obs, _ = env.reset(seed=args.seed)
    last_action = torch.zeros(n, 6)
    autoreset = np.zeros(n, dtype=bool)  # this step only resets (NEXT_STEP autoreset)
    finished, curve, frames, t0 = [], [], 0, time.time()

    def tensors(o):
        return torch.from_numpy(o["features"]), torch.from_numpy(o["target_embedding"])

    while frames < args.frames:
        logps, values, rewards, masks, keeps, entropies = [], [], [], [], [], []
        for _ in range(args.steps):
            f, t = tensors(obs)
            logits, value = model(f, t, last_action)
            dist = torch.distributions.Categorical(logits=logits)
            action = dist.sample()
            obs, reward, term, trunc, info = env.step(action.numpy())
            keep = torch.from_numpy(~autoreset).float()  # reset steps teach nothing
            done = term | trunc
            logps.append(dist.log_prob(action))
            entropies.append(dist.entropy())
            values.append(value)
            rewards.append(torch.from_numpy(reward))
            masks.append(torch.from_numpy(~done).float())
            keeps.append(keep)
            last_action = nn.functional.one_hot(action, 6).float() * torch.from_numpy(~done).float()[:, None]
            for i in np.flatnonzero(done):
                finished.append(bool(info["success"][i]))
            autoreset = done
            frames += n
        with torch.no_grad():
            _, next_value = model(*tensors(obs), last_action)
        ret, returns = next_value, []
        for r, m in zip(reversed(rewards), reversed(masks)):
            ret = r + args.gamma * ret * m
            returns.append(ret)
        returns = torch.stack(returns[::-1])
        values, logps = torch.stack(values), torch.stack(logps)
        keeps, entropies = torch.stack(keeps), torch.stack(entropies)
        adv = (returns - values).detach()
        denom = keeps.sum().clamp(min=1)
        loss = (-(logps * adv * keeps).sum() + 0.5 * ((returns - values) ** 2 * keeps).sum()
                - args.entropy * (entropies * keeps).sum()) / denom
        opt.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(model.parameters(), 0.5)
        opt.step()
        if len(finished) >= 200:
            rate = 100 * np.mean(finished)
            fps = frames / (time.time() - t0)
            curve.append((frames, rate))
            print(f"frames {frames:>8}  training success {rate:5.1f}%  ({len(finished)} episodes)  {fps:,.0f} frames/s")
            finished = []
    if args.curve:
        with open(args.curve, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["frames", "training_success_percent"])
            w.writerows(curve)


if __name__ == "__main__":
    main()
