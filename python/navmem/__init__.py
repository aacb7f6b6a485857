"""navmem: target-driven visual navigation with an environment map memory.

Gymnasium environments on navmem's discrete AI2-THOR simulator (registered on import):

    >>> import gymnasium, navmem
    >>> env = gymnasium.make("navmem/ObjectNav-v0", split="val", observation="rgb")
    >>> obs, info = env.reset(seed=0)
    >>> sorted(obs)
    ['rgb', 'target', 'target_embedding']

``navmem/ObjectNav-v0`` is the navigation task of ``navmem eval`` (SAVN's rules and
reward); ``navmem/Explore-v0`` the exploration stage (the paper's Eq. 1 reward, 200
steps). ``gymnasium.make_vec("navmem/ObjectNav-v0", num_envs=N,
vectorization_mode="vector_entry_point")`` steps N episodes in Rust threads per call.
:func:`evaluate` gives Table 1's figures of the shipped agents, :class:`Agent` acts with
them from Python (the memory agent on ``navmem/ObjectNav-v0`` with ``memory=True``),
:class:`MemoryGraph` builds and queries the map memory of an exploration, and
:mod:`navmem.distributed` spreads an evaluation over Ray workers.
"""

from __future__ import annotations

import json
from typing import Any, Optional

import gymnasium

from . import _native
from ._native import MemoryGraph, episode_ids, episode_seed
from .envs import ACTIONS, ExploreEnv, ObjectNavEnv

__all__ = [
    "ACTIONS",
    "Agent",
    "ExploreEnv",
    "Explorer",
    "MemoryGraph",
    "ObjectNavEnv",
    "episode_ids",
    "episode_seed",
    "evaluate",
]


class Agent:
    """A shipped agent acting on observations: ``"random"``, ``"baseline"``,
    ``"control"`` (the equal-budget no-memory control) or ``"memory"`` (the shipped
    checkpoint, or ``checkpoint``). The memory agent's policy
    reads the view and the map memory's hints: play it on ``navmem/ObjectNav-v0`` with
    ``memory=True``, whose reset runs the exploration stage and whose observations carry
    ``"hints"``.

    ``agent.reset(target, seed)`` starts an episode, ``agent.act(obs, step,
    last_action_success)`` returns the next action; with ``seed =
    navmem.episode_seed(eval_seed, episode_id)`` (and, for the memory agent, the env
    reset with ``seed=eval_seed, options={"episode": episode_id}``) the actions are those
    of ``navmem eval``.
    """

    def __init__(self, kind: str, checkpoint: Optional[str] = None, greedy: bool = False,
                 home: Optional[str] = None) -> None:
        self.kind = kind
        self._core = _native.AgentCore(kind, checkpoint, greedy, home)

    def reset(self, target: str, seed: int) -> None:
        """Start an episode towards the category ``target``."""
        self._core.reset(target, int(seed))

    @property
    def num_hints(self) -> int:
        """Hints the agent reads per view (3 for the shipped memory agent, else 0)."""
        return self._core.num_hints

    def act(self, obs: dict, step: int, last_action_success: bool = True) -> int:
        """The next action (0-5) for observation ``obs`` (its ``"features"`` and, for the
        memory agent, its ``"hints"`` are read; the random agent reads nothing)."""
        return self._core.act(obs.get("features"), int(step), bool(last_action_success),
                              obs.get("hints"))


class Explorer:
    """The shipped exploration policy (or ``checkpoint``) acting on observations of
    ``navmem/Explore-v0`` (features): ``explorer.reset(seed)`` starts a room,
    ``explorer.act(obs, step, last_action_success)`` returns the next action."""

    def __init__(self, checkpoint: Optional[str] = None, greedy: bool = False,
                 home: Optional[str] = None) -> None:
        self._core = _native.ExplorerCore(checkpoint, greedy, home)

    def reset(self, seed: int) -> None:
        """Start exploring a new room."""
        self._core.reset(int(seed))

    def act(self, obs: dict, step: int, last_action_success: bool = True) -> int:
        """The next action (0-5) for observation ``obs`` (its ``"features"``)."""
        return self._core.act(obs["features"], int(step), bool(last_action_success))


def evaluate(agent: str = "baseline", split: str = "test", seeds: int = 1, seed: int = 0,
             sample: Optional[int] = None, episodes: Optional[str] = None,
             checkpoint: Optional[str] = None, greedy: bool = False, alone: bool = False,
             explore_from: str = "start", home: Optional[str] = None,
             cache_dir: Optional[str] = None, dataset: Optional[str] = None,
             features: str = "resnet18_featuremap.hdf5") -> dict[str, Any]:
    """Table 1's figures (Success, SPL; all episodes and L >= 5; per room type; mean, std
    and each seed) of ``agent`` on the split's shipped episodes: the same dict as
    ``navmem eval --agent AGENT --json`` prints. Agents: ``"random"``, ``"oracle"``,
    ``"baseline"``, ``"control"`` (the baseline fine-tuned as long as the memory policy,
    without hints), ``"memory"`` (the paper's), ``"planner"`` and ``"pose-memory"`` (the
    pose-aware memory agent). The memory agents are compared with the baseline and random
    on the same episodes (under ``"compared"``) unless ``alone``. With ``dataset`` (a SAVN-format folder) the scenes come from it and the
    learned agents read each state's features from its scene folders' ``features`` file,
    as ``navmem eval --dataset DIR --features FILE``."""
    text = _native.evaluate_json(agent, split, seeds, seed, sample, episodes, checkpoint,
                                 greedy, alone, explore_from, home, cache_dir, dataset,
                                 features)
    return json.loads(text)


gymnasium.register(
    id="navmem/ObjectNav-v0",
    entry_point="navmem.envs:ObjectNavEnv",
    vector_entry_point="navmem.vector:ObjectNavVectorEnv",
)
gymnasium.register(id="navmem/Explore-v0", entry_point="navmem.envs:ExploreEnv")
