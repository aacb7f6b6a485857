"""A batched vector environment: N navigation episodes stepped in Rust threads per call."""

from __future__ import annotations

from typing import Any, Optional, Sequence

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _native
from .envs import ACTIONS, make_rooms, objectnav_space


class ObjectNavVectorEnv(VectorEnv):
    """``num_envs`` episodes of ``navmem/ObjectNav-v0`` stepped together: one call steps
    every episode in Rust threads and writes all views into one batch array (EnvPool's
    idea). Episodes are drawn (environment i's stream seeded by ``seed + i``, so it plays
    what ``ObjectNavEnv`` plays after ``reset(seed=seed + i)`` and plain resets); an
    episode that ended is reset at the next step (``AutoresetMode.NEXT_STEP``: that step's
    action is ignored, its reward is 0). Infos are arrays with ``_key`` masks; ``success``
    and ``spl`` are set where an episode ended."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, split: str = "train", observation: str = "features",
                 image_size: Sequence[int] = (128, 128), max_steps: Optional[int] = None,
                 scenes: Optional[Sequence[str]] = None, home: Optional[str] = None,
                 cache_dir: Optional[str] = None, memory: bool = False,
                 **kwargs: Any) -> None:
        if kwargs:
            raise TypeError(f"unknown arguments {sorted(kwargs)}")
        if memory:
            raise ValueError("memory=True: the map memory runs in the single env only; use "
                             "vectorization_mode='sync' or 'async' for several")
        if max_steps is not None and int(max_steps) < 1:
            raise ValueError(f"max_steps {max_steps}: must be at least 1")
        self.rooms = make_rooms(split, observation, image_size, scenes, home, cache_dir)
        self._core = _native.VecNavCore(self.rooms, int(num_envs),
                                        None if max_steps is None else int(max_steps))
        self.num_envs = int(num_envs)
        self.single_observation_space, self.categories, self._embeddings = objectnav_space(
            self.rooms)
        self.single_action_space = spaces.Discrete(len(ACTIONS))
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._seeded = False

    def _finish(self, obs: dict) -> dict:
        t = obs["target"]
        obs["target_embedding"] = self._embeddings[t]
        return obs

    def reset(self, *, seed: Optional[int] = None,
              options: Optional[dict] = None) -> tuple[dict, dict]:
        if isinstance(seed, (list, tuple)):
            raise ValueError("seed: one int (environment i uses seed + i)")
        if seed is None and not self._seeded:
            seed = int(np.random.default_rng().integers(2**62))
        self._seeded = True
        obs = self._core.reset(None if seed is None else int(seed))
        return self._finish(obs), {}

    def step(self, actions: Any) -> tuple[dict, np.ndarray, np.ndarray, np.ndarray, dict]:
        a = np.asarray(actions, dtype=np.int64).reshape(self.num_envs)
        obs, reward, terminated, truncated, info = self._core.step(a)
        ended = terminated | truncated
        out = {
            "last_action_success": info["last_action_success"],
            "_last_action_success": ~info["reset"],
            "optimal_length": info["optimal_length"],
            "_optimal_length": np.ones(self.num_envs, dtype=bool),
            "steps": info["steps"],
            "_steps": np.ones(self.num_envs, dtype=bool),
            "success": info["success"] & ended,
            "_success": ended,
            "spl": np.where(ended, info["spl"], 0.0),
            "_spl": ended,
        }
        return self._finish(obs), reward, terminated, truncated, out
