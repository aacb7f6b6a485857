"""Gymnasium environments over navmem's Rust core (see :mod:`navmem`)."""

from __future__ import annotations

from typing import Any, Optional, Sequence

import gymnasium
import numpy as np
from gymnasium import spaces

from . import _native

ACTIONS: tuple = tuple(_native.ACTIONS)
"""SAVN's action order: MoveAhead, RotateLeft, RotateRight, LookUp, LookDown, Done."""

# The feature cache stores float16: every feature lies within its finite range.
_F16_MAX = float(np.finfo(np.float16).max)
# Planar depth in metres: the rooms are under 15 m across, 0 where nothing is hit.
_DEPTH_MAX = 50.0


def _view_spaces(rooms: "_native.Rooms") -> dict:
    features, rgb, depth = rooms.observes
    h, w = rooms.image_size
    out = {}
    if features:
        out["features"] = spaces.Box(-_F16_MAX, _F16_MAX, rooms.feature_shape, np.float32)
    if rgb:
        out["rgb"] = spaces.Box(0, 255, (h, w, 3), np.uint8)
    if depth:
        out["depth"] = spaces.Box(0.0, _DEPTH_MAX, (h, w), np.float32)
    return out


def objectnav_space(rooms: "_native.Rooms") -> tuple:
    """The navigation task's observation space of `rooms`, with the split's categories
    and their embeddings (float32, one row per category)."""
    categories = list(rooms.categories)
    emb = np.stack([rooms.embedding(c) for c in categories]).astype(np.float32)
    views = _view_spaces(rooms)
    views["target"] = spaces.Discrete(len(categories))
    views["target_embedding"] = spaces.Box(float(emb.min()), float(emb.max()),
                                           (emb.shape[1],), np.float32)
    return spaces.Dict(views), categories, emb


def make_rooms(split: str, observation: str, image_size: Sequence[int],
               scenes: Optional[Sequence[str]], home: Optional[str],
               cache_dir: Optional[str]) -> "_native.Rooms":
    """The native rooms of a split (errors name the bad value)."""
    if len(image_size) != 2:
        raise ValueError(f"image_size {tuple(image_size)}: expected (height, width)")
    h, w = (int(v) for v in image_size)
    return _native.Rooms(split, observation, (h, w), list(scenes) if scenes else None,
                         home, cache_dir)


class ObjectNavEnv(gymnasium.Env):
    """The navigation task of ``navmem eval``: find the target category and say Done with it
    in view (SAVN's rules: any Done ends the episode; 100 steps, 200 in living rooms;
    reward +5 for a successful Done, -0.01 for every other action).

    Observation: a Dict of ``"features"`` (float32 C x 7 x 7 of the default encoder),
    ``"rgb"`` (uint8 H x W x 3) and/or ``"depth"`` (float32 H x W, metres) as
    ``observation`` says ("features", "rgb" or "rgbd"), ``"target"`` (the category's index
    among the split's) and ``"target_embedding"`` (its GloVe 50-d vector). Actions: SAVN's
    six (:data:`ACTIONS`).

    With ``memory=True`` every reset first runs the paper's exploration stage from the
    episode's start (the shipped explorer, 200 steps, not counted in the path) and builds
    the map memory from what it saw (S_f shortcuts, S_o's target node); each observation
    then also holds ``"hints"`` (float32 ``hints`` x C x 7 x 7: the features of the next
    node on the route to the target from each of S_f's top relocalisation candidates, the
    memory policy's extra input), and :attr:`memory` is the episode's
    :class:`navmem.MemoryGraph`. The hints are those ``navmem eval --agent memory`` gives
    its policy: shipped episode i reset with ``seed=s`` explores as ``navmem eval --seed
    s`` does.

    ``reset(options={"episode": i})`` plays the split's shipped episode i as ``navmem eval``
    does; ``reset(seed=s)`` draws an episode deterministically (a room type, a room, a
    target in it, a start that does not see it). ``info`` has ``scene``, ``target``,
    ``optimal_length``, ``last_action_success``, ``steps`` and, when the episode ends,
    ``success`` and ``spl``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(self, split: str = "train", observation: str = "features",
                 image_size: Sequence[int] = (128, 128), seed: Optional[int] = None,
                 max_steps: Optional[int] = None, scenes: Optional[Sequence[str]] = None,
                 render_mode: Optional[str] = None, home: Optional[str] = None,
                 cache_dir: Optional[str] = None, memory: bool = False,
                 hints: int = 3) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r}: expected None or 'rgb_array'")
        if max_steps is not None and int(max_steps) < 1:
            raise ValueError(f"max_steps {max_steps}: must be at least 1")
        if memory and int(hints) < 1:
            raise ValueError(f"hints {hints}: the memory gives at least one hint per view")
        self.rooms = make_rooms(split, observation, image_size, scenes, home, cache_dir)
        self._core = _native.NavCore(self.rooms, None if max_steps is None else int(max_steps),
                                     int(hints) if memory else None)
        self.render_mode = render_mode
        self.observation_space, self.categories, self._embeddings = objectnav_space(self.rooms)
        if memory:
            c, h, w = self.rooms.feature_shape
            self.observation_space["hints"] = spaces.Box(-_F16_MAX, _F16_MAX,
                                                         (int(hints), c, h, w), np.float32)
        self._memory = bool(memory)
        self.action_space = spaces.Discrete(len(ACTIONS))
        self._seed = seed
        self._seeded = False
        self._episode: Optional[int] = None
        self._last_obs: Optional[dict] = None
        self._hint_nodes: Optional[np.ndarray] = None

    @property
    def num_episodes(self) -> int:
        """Shipped episodes of the split in these rooms (0 for the training split)."""
        return self.rooms.num_episodes

    @property
    def memory(self) -> Optional["_native.MemoryGraph"]:
        """The episode's map memory (``memory=True``, after a reset), else None."""
        return self._core.memory() if self._memory else None

    def _obs(self) -> dict:
        obs = self._core.observe()
        if self._memory:
            self._hint_nodes = obs.pop("hint_nodes")
        t = self._core.episode()["target_index"]
        obs["target"] = np.int64(t)
        obs["target_embedding"] = self._embeddings[t].copy()
        self._last_obs = obs
        return obs

    def _info(self) -> dict:
        ep = self._core.episode()
        info = {"scene": ep["scene"], "target": ep["target"],
                "optimal_length": ep["optimal_length"], "steps": self._core.steps}
        if self._episode is not None:
            info["episode"] = self._episode
        if self._memory and self._hint_nodes is not None:
            info["hint_nodes"] = self._hint_nodes
        return info

    def reset(self, *, seed: Optional[int] = None,
              options: Optional[dict] = None) -> tuple[dict, dict]:
        super().reset(seed=seed)
        if options and "episode" in options:
            self._episode = int(options["episode"])
            self._core.reset_episode(self._episode, 0 if seed is None else int(seed))
        else:
            self._episode = None
            if seed is None and not self._seeded:
                seed = self._seed if self._seed is not None else int(self.np_random.integers(2**63))
            self._core.reset_seeded(None if seed is None else int(seed))
            self._seeded = True
        obs = self._obs()
        info = self._info()
        info["last_action_success"] = True
        return obs, info

    def step(self, action: Any) -> tuple[dict, float, bool, bool, dict]:
        reward, terminated, truncated, ok, success = self._core.step(int(action))
        obs = self._obs()
        info = self._info()
        info["last_action_success"] = ok
        if terminated or truncated:
            info["success"] = success
            info["spl"] = self._core.spl
        return obs, float(reward), terminated, truncated, info

    def render(self) -> Optional[np.ndarray]:
        """The RGB view (``render_mode="rgb_array"``), whatever the observation."""
        if self.render_mode != "rgb_array" or self._last_obs is None:
            return None
        if "rgb" in self._last_obs:
            return self._last_obs["rgb"]
        return self._core.render_rgb()


class ExploreEnv(gymnasium.Env):
    """The exploration stage of the paper: no target; the reward of Eq. 1 (+10 / N_obj the
    first time each of the room's N_obj objects is seen in the run, -0.01 for a step that
    reveals nothing); 200 steps (truncation); Done is a turn that moves nothing.
    ``reset(options={"episode": i})`` explores from the start of shipped episode i (the
    protocol), ``reset(seed=s)`` from a drawn room and start. ``info["objects_found"]``
    is the fraction of the room's objects seen so far."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(self, split: str = "train", observation: str = "features",
                 image_size: Sequence[int] = (128, 128), seed: Optional[int] = None,
                 scenes: Optional[Sequence[str]] = None, render_mode: Optional[str] = None,
                 home: Optional[str] = None, cache_dir: Optional[str] = None) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r}: expected None or 'rgb_array'")
        self.rooms = make_rooms(split, observation, image_size, scenes, home, cache_dir)
        self._core = _native.ExploreCore(self.rooms)
        self.render_mode = render_mode
        self.observation_space = spaces.Dict(_view_spaces(self.rooms))
        self.action_space = spaces.Discrete(len(ACTIONS))
        self._seed = seed
        self._seeded = False
        self._last_obs: Optional[dict] = None

    def _obs(self) -> dict:
        self._last_obs = self._core.observe()
        return self._last_obs

    def reset(self, *, seed: Optional[int] = None,
              options: Optional[dict] = None) -> tuple[dict, dict]:
        super().reset(seed=seed)
        if options and "episode" in options:
            self._core.reset_episode(int(options["episode"]))
        else:
            if seed is None and not self._seeded:
                seed = self._seed if self._seed is not None else int(self.np_random.integers(2**63))
            self._core.reset_seeded(None if seed is None else int(seed))
            self._seeded = True
        return self._obs(), {"scene": self._core.scene, "objects_found": self._core.objects_found}

    def step(self, action: Any) -> tuple[dict, float, bool, bool, dict]:
        reward, terminated, truncated, ok = self._core.step(int(action))
        info = {"scene": self._core.scene, "objects_found": self._core.objects_found,
                "last_action_success": ok}
        return self._obs(), float(reward), terminated, truncated, info

    def render(self) -> Optional[np.ndarray]:
        """The RGB view (``render_mode="rgb_array"``), whatever the observation."""
        if self.render_mode != "rgb_array" or self._last_obs is None:
            return None
        if "rgb" in self._last_obs:
            return self._last_obs["rgb"]
        return self._core.render_rgb()
