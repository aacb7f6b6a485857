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
