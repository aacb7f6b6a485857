"""PPO from RLlib (new API stack, PyTorch) on navmem/ObjectNav-v0 with the batched
vector env: each EnvRunner steps its episodes in Rust threads in one call.

    pip install "ray[rllib]==2.60.0" torch
    navmem features --split train          # the feature cache, once (a few minutes)
    python3 python/examples/rllib_ppo.py --iterations 10

(Without the cache, the first EnvRunner encodes the 80 training rooms and overruns
RLlib's sample timeout.)

The env is registered with ``tune.register_env`` (Gymnasium's registry does not reach
Ray's workers); ``navmem.distributed.make_env`` returns the vector env when RLlib asks
for ``num_envs`` environments under ``gym_env_vectorize_mode="vector_entry_point"``.
The Dict observation (features, target, target embedding) is flattened by RLlib's
``FlattenObservations`` connector into the default MLP's input. On a Ray cluster, start
the script on the head node with ``--address auto`` and raise ``--env-runners``: every
node needs navmem installed (the same wheel and weights).

Each iteration prints the frames sampled so far, the training success of the episodes
that ended in it (SAVN's 30-step training episodes in the 80 training rooms, so not
comparable with Table 1), the mean return and the time.
"""

from __future__ import annotations

import argparse
import json
import time

import ray
from ray import tune
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.connectors.env_to_module import FlattenObservations
from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

from navmem.distributed import make_env


def on_episode_end(episode, metrics_logger, **_):
    """Log whether the episode ended with a successful Done (the env's info)."""
    info = episode.get_infos(-1)
    metrics_logger.log_value("success", float(bool(info.get("success", False))),
                             reduce="mean", window=500)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--iterations", type=int, default=10)
    p.add_argument("--env-runners", type=int, default=1)
    p.add_argument("--num-envs", type=int, default=16, help="episodes per EnvRunner")
    p.add_argument("--batch", type=int, default=4000, help="frames per PPO iteration")
    p.add_argument("--max-steps", type=int, default=30, help="training episode length")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--address", default=None, help="a Ray cluster ('auto'), else local")
    p.add_argument("--json", default=None, help="write the per-iteration results here")
    args = p.parse_args()

    ray.init(address=args.address, num_cpus=None if args.address else 2)
    tune.register_env("navmem-objectnav", make_env)
    config = (
        PPOConfig()
        .environment("navmem-objectnav",
                     env_config={"split": "train", "max_steps": args.max_steps})
        .env_runners(
            num_env_runners=args.env_runners,
            num_envs_per_env_runner=args.num_envs,
            gym_env_vectorize_mode="vector_entry_point",
            env_to_module_connector=lambda env, spaces, device: FlattenObservations(),
        )
        .training(train_batch_size_per_learner=args.batch, minibatch_size=500,
                  num_epochs=4, lr=3e-4, entropy_coeff=0.01)
        .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=[256, 256]))
        .callbacks(on_episode_end=on_episode_end)
        .debugging(seed=args.seed)
    )
    algo = config.build_algo()
    rows, t0 = [], time.time()
    for it in range(args.iterations):
        r = algo.train()
        runners = r["env_runners"]
        row = {
            "iteration": it + 1,
            "frames": int(runners["num_env_steps_sampled_lifetime"]),
            "success": round(100 * float(runners.get("success", float("nan"))), 1),
            "return": round(float(runners.get("episode_return_mean", float("nan"))), 3),
            "seconds": round(time.time() - t0, 1),
        }
        rows.append(row)
        print(json.dumps(row), flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    algo.stop()
    ray.shutdown()


if __name__ == "__main__":
    main()
