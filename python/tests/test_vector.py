"""The batched vector environment equals N single environments."""

import gymnasium
import numpy as np
import pytest

import navmem
from navmem.vector import ObjectNavVectorEnv

ROOMS = ["FloorPlan26", "FloorPlan426"]


@pytest.mark.parametrize("observation", ["features", "rgb"])
def test_vector_env_equals_single_envs(observation, cache_dir):
    n, seed, steps = 4, 11, 80
    kw = dict(split="test", observation=observation, image_size=(16, 16), max_steps=12,
              scenes=ROOMS, cache_dir=cache_dir)
    vec = gymnasium.make_vec("navmem/ObjectNav-v0", num_envs=n,
                             vectorization_mode="vector_entry_point", **kw)
    singles = [navmem.ObjectNavEnv(**kw) for _ in range(n)]
    key = "features" if observation == "features" else "rgb"
    vobs, _ = vec.reset(seed=seed)
    sobs = [e.reset(seed=seed + i)[0] for i, e in enumerate(singles)]
    ended = [False] * n
    rng = np.random.default_rng(0)
    episodes_ended = 0
    for _ in range(steps):
        for i in range(n):
            np.testing.assert_array_equal(vobs[key][i], sobs[i][key])
            assert vobs["target"][i] == sobs[i]["target"]
            np.testing.assert_array_equal(vobs["target_embedding"][i], sobs[i]["target_embedding"])
        actions = rng.integers(0, 6, size=n)
        vobs, vr, vterm, vtrunc, vinfo = vec.step(actions)
        for i, e in enumerate(singles):
            if ended[i]:  # next-step autoreset: the vector resets this env now
                sobs[i], _ = e.reset()
                assert vr[i] == 0 and not vterm[i] and not vtrunc[i]
                ended[i] = False
                continue
            sobs[i], r, term, trunc, info = e.step(int(actions[i]))
            assert (vr[i], vterm[i], vtrunc[i]) == (np.float32(r), term, trunc)
            if term or trunc:
                ended[i] = True
                episodes_ended += 1
                assert vinfo["_success"][i] and vinfo["success"][i] == info["success"]
                assert vinfo["spl"][i] == pytest.approx(info["spl"])
    assert episodes_ended >= n  # every env went through at least one autoreset
    assert vobs in vec.observation_space


def test_vector_env_spaces_and_errors(cache_dir):
    vec = ObjectNavVectorEnv(num_envs=3, split="test", scenes=ROOMS, cache_dir=cache_dir)
    assert vec.num_envs == 3
    assert vec.observation_space["features"].shape == (3, 32, 7, 7)
    obs, _ = vec.reset(seed=0)
    with pytest.raises(ValueError, match="2 actions for 3"):
        vec._core.step(np.zeros(2, dtype=np.int64))
    with pytest.raises(ValueError, match="action 9"):
        vec.step(np.array([0, 9, 0]))
    with pytest.raises(ValueError, match="num_envs 0"):
        ObjectNavVectorEnv(num_envs=0, split="test", scenes=ROOMS, cache_dir=cache_dir)


def test_async_vector_env_works(cache_dir):
    vec = gymnasium.make_vec("navmem/ObjectNav-v0", num_envs=2, vectorization_mode="async",
                             split="test", observation="rgb", image_size=(8, 8), scenes=ROOMS,
                             cache_dir=cache_dir)
    obs, _ = vec.reset(seed=0)
    assert obs["rgb"].shape == (2, 8, 8, 3)
    obs, r, term, trunc, _ = vec.step(np.array([0, 1]))
    assert r.shape == (2,)
    vec.close()
