"""Steps/s of the batched vector environment against Gymnasium's SyncVectorEnv over the
single environment, for feature and 128 x 128 RGB observations, in one run (docs/python.md
has a table). Usage: python3 python/bench/vector_env.py [--steps 2000] [--json]"""

import argparse
import json
import time

import gymnasium
import numpy as np

import navmem
from navmem.vector import ObjectNavVectorEnv

ROOMS = ["FloorPlan26", "FloorPlan226", "FloorPlan326", "FloorPlan426"]


def rate(step, n, total_steps, rng, repeats=3):
    """Environment steps per second of `step` (called with N random actions): the median
    of `repeats` runs of `total_steps`, after one run that warms every environment up
    (rooms built, renderers made, the first resets done)."""
    calls = max(1, total_steps // n)
    rates = []
    for k in range(repeats + 1):
        # Random actions, Done included (episodes end and reset as in training).
        actions = [rng.integers(0, 6, size=n) for _ in range(calls)]
        t = time.perf_counter()
        for a in actions:
            step(a)
        if k > 0:
            rates.append(calls * n / (time.perf_counter() - t))
    return float(np.median(rates))


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--steps", type=int, default=2000, help="environment steps per measurement")
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    rng = np.random.default_rng(0)
    rows = []
    for observation in ["features", "rgb"]:
        kw = dict(split="test", observation=observation, image_size=(128, 128), scenes=ROOMS)
        for n in [1, 16, 64]:
            vec = ObjectNavVectorEnv(num_envs=n, **kw)
            vec.reset(seed=0)
            native = rate(vec.step, n, args.steps, rng)
            core = rate(lambda a: vec._core.step(a), n, args.steps, rng)
            sync = gymnasium.vector.SyncVectorEnv(
                [lambda: navmem.ObjectNavEnv(**kw) for _ in range(n)])
            # Each single env builds its own rooms: let every one see every room first.
            for e in sync.envs:
                for s in range(16):
                    e.reset(seed=s)
            sync.reset(seed=0)
            synced = rate(sync.step, n, max(args.steps // 4, n), rng)
            rows.append({"observation": observation, "num_envs": n,
                         "vector_steps_per_s": native, "rust_call_steps_per_s": core,
                         "sync_vector_steps_per_s": synced, "speedup": native / synced})
            sync.close()
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    print("| observation | N | navmem vector env | its Rust call alone | SyncVectorEnv | speed-up |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['observation']} | {r['num_envs']} | {r['vector_steps_per_s']:,.0f} | "
              f"{r['rust_call_steps_per_s']:,.0f} | {r['sync_vector_steps_per_s']:,.0f} | "
              f"{r['speedup']:.1f}x |")


if __name__ == "__main__":
    main()
