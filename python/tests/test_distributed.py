"""Evaluation over Ray tasks equals the one-process evaluation."""

import pytest

import navmem

ray = pytest.importorskip("ray")


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_ray_evaluation_equals_navmem_eval(local_ray, cache_dir):
    from navmem import distributed

    spread = distributed.evaluate("random", split="test", seeds=2, sample=50, chunks=3,
                                  cache_dir=cache_dir)
    whole = navmem.evaluate("random", split="test", seeds=2, sample=50, cache_dir=cache_dir)
    assert spread == whole


def test_ray_evaluation_of_the_memory_agent_equals_navmem_eval(local_ray, cache_dir):
    from navmem import distributed

    spread = distributed.evaluate("memory", split="test", sample=12, chunks=2,
                                  cache_dir=cache_dir)
    whole = navmem.evaluate("memory", split="test", sample=12, alone=True, cache_dir=cache_dir)
    assert spread == whole


def test_ray_evaluation_on_a_dataset_equals_navmem_eval(local_ray, cache_dir, tmp_path):
    """A built-in room exported with its features: the Ray evaluation draws the same
    episodes from the dataset's scenes and gives navmem.evaluate(dataset=...)'s figures."""
    import os
    import subprocess

    from navmem import distributed

    from test_cli_equality import navmem_bin

    data = tmp_path / "data"
    out = subprocess.run([navmem_bin(), "export", "--scenes", "FloorPlan26", "--features",
                          "feats.hdf5", "--out", str(data)], capture_output=True, text=True,
                         env={**os.environ, "NAVMEM_CACHE": cache_dir}, timeout=900)
    assert out.returncode == 0, out.stderr
    kw = dict(split="test", sample=8, cache_dir=cache_dir, dataset=str(data),
              features="feats.hdf5")
    spread = distributed.evaluate("baseline", chunks=2, **kw)
    assert spread["overall"]["episodes"] == 8
    assert spread == navmem.evaluate("baseline", alone=True, **kw)


def test_make_env_builds_what_an_engine_asks_for(cache_dir):
    """The config factory that RLlib's tune.register_env takes: the vector env when asked
    for num_envs (gym_env_vectorize_mode="vector_entry_point"), the single env otherwise;
    it pickles by reference, so Ray's workers can build it."""
    import pickle

    import gymnasium

    from navmem.distributed import make_env
    from navmem.vector import ObjectNavVectorEnv

    assert pickle.loads(pickle.dumps(make_env)) is make_env
    single = make_env({"split": "val", "max_steps": 5, "cache_dir": cache_dir})
    assert isinstance(single, navmem.ObjectNavEnv)
    vec = make_env({"split": "val", "max_steps": 5, "cache_dir": cache_dir, "num_envs": 3})
    assert isinstance(vec, ObjectNavVectorEnv) and vec.num_envs == 3
    assert vec.single_observation_space == single.observation_space
    obs, _ = vec.reset(seed=4)
    assert obs["features"].shape[0] == 3
    explore = make_env({"env": "explore", "split": "val", "cache_dir": cache_dir})
    assert isinstance(explore, navmem.ExploreEnv)
    assert isinstance(make_env({"split": "val", "memory": True, "cache_dir": cache_dir}).
                      observation_space["hints"], gymnasium.spaces.Box)
    with pytest.raises(ValueError, match="env 'walk'"):
        make_env({"env": "walk"})
    with pytest.raises(ValueError, match="no batched version"):
        make_env({"env": "explore", "num_envs": 2})
