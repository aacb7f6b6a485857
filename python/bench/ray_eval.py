"""Wall time of an evaluation spread over 1 and 2 Ray workers against the one-process
evaluation, same figures checked. Usage: python3 python/bench/ray_eval.py [--agent baseline]
[--sample 200]"""

import argparse
import os
import time

import ray

import navmem
from navmem import distributed


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--agent", default="baseline")
    p.add_argument("--sample", type=int, default=200)
    p.add_argument("--chunks", type=int, default=4)
    args = p.parse_args()
    t = time.perf_counter()
    whole = navmem.evaluate(args.agent, split="test", sample=args.sample, alone=True)
    print(f"one process ({os.cpu_count()} cores, rayon): {time.perf_counter() - t:.1f} s")
    for workers in (1, 2):
        # Each task's Rust pool gets the cores of its share.
        os.environ["RAYON_NUM_THREADS"] = str(max(1, os.cpu_count() // workers))
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False,
                 runtime_env={"env_vars": {"RAYON_NUM_THREADS": os.environ["RAYON_NUM_THREADS"]}})
        t = time.perf_counter()
        spread = distributed.evaluate(args.agent, split="test", sample=args.sample,
                                      chunks=args.chunks)
        dt = time.perf_counter() - t
        ray.shutdown()
        same = "same figures" if spread == whole else "DIFFERENT figures"
        print(f"ray, {workers} worker(s), {args.chunks} tasks: {dt:.1f} s ({same}: "
              f"Success {spread['overall']['success']:.2f}, SPL {spread['overall']['spl']:.2f})")


if __name__ == "__main__":
    main()
