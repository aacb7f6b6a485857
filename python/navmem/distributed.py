"""Evaluation spread over Ray workers: tasks over (seed, chunk of episodes), joined in
episode order into the figures of :func:`navmem.evaluate` (bit for bit)."""

from __future__ import annotations

import json
from typing import Any, Optional

from . import _native


def evaluate(agent: str = "baseline", split: str = "test", seeds: int = 1, seed: int = 0,
             sample: Optional[int] = None, chunks: int = 8, checkpoint: Optional[str] = None,
             greedy: bool = False, explore_from: str = "start", home: Optional[str] = None,
             cache_dir: Optional[str] = None, dataset: Optional[str] = None,
             features: str = "resnet18_featuremap.hdf5",
             num_cpus_per_task: float = 1.0) -> dict[str, Any]:
    """Table 1's figures of one agent (as ``navmem.evaluate(..., alone=True)``) computed by
    ``seeds x chunks`` Ray tasks. Ray must be initialised (``ray.init()`` locally, or
    ``ray.init(address="auto")`` on a cluster whose nodes have navmem installed with the
    same weights). With ``dataset`` (a SAVN-format folder every node can read) the
    episodes are drawn from its scenes and the learned agents read its ``features`` files,
    as ``navmem.evaluate(dataset=..., features=...)``."""
    import ray

    if seeds < 1 or chunks < 1:
        raise ValueError(f"seeds {seeds}, chunks {chunks}: both must be at least 1")
    ids = _native.episode_ids(split, sample, home, dataset)
    size = -(-len(ids) // chunks)
    pieces = [ids[i:i + size] for i in range(0, len(ids), size)]

    @ray.remote(num_cpus=num_cpus_per_task)
    def piece(ids_: list, seed_: int) -> list:
        return _native.evaluate_piece(agent, ids_, seed_, split, None, checkpoint, greedy,
                                      explore_from, home, cache_dir, dataset, features)

    all_seeds = list(range(seed, seed + seeds))
    refs = [[piece.remote(p, s) for p in pieces] for s in all_seeds]
    outcomes = [[o for part in ray.get(row) for o in part] for row in refs]
    return json.loads(_native.summary_json(agent, split, all_seeds, outcomes))


def make_env(config: dict) -> Any:
    """An environment from a plain config dict, for engines that build environments in
    their workers (RLlib's ``tune.register_env("navmem", navmem.distributed.make_env)``):
    with ``"num_envs"`` the batched :class:`navmem.vector.ObjectNavVectorEnv` (what RLlib
    asks for under ``gym_env_vectorize_mode="vector_entry_point"``), else
    :class:`navmem.ObjectNavEnv`; ``"env": "explore"`` gives :class:`navmem.ExploreEnv`.
    The other keys are the environment's keyword arguments. A plain function, so it
    pickles by reference."""
    from .envs import ExploreEnv, ObjectNavEnv
    from .vector import ObjectNavVectorEnv

    kw = dict(config)
    kind = kw.pop("env", "objectnav")
    num_envs = kw.pop("num_envs", None)
    if kind == "explore":
        if num_envs is not None:
            raise ValueError("num_envs: the exploration env has no batched version; "
                             "use gym_env_vectorize_mode='sync'")
        return ExploreEnv(**kw)
    if kind != "objectnav":
        raise ValueError(f"env {kind!r}: expected 'objectnav' or 'explore'")
    if num_envs is not None:
        return ObjectNavVectorEnv(num_envs=int(num_envs), **kw)
    return ObjectNavEnv(**kw)
