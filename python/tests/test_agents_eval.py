"""The shipped agents from Python: playing the shipped episodes through the Gymnasium
environment gives the figures of the Rust evaluation (navmem.evaluate = navmem eval)."""

import numpy as np
import pytest

import navmem


def play_through_env(env, agent, ids, eval_seed=0):
    """Success and SPL (percent) of `agent` acting in `env` on shipped episodes `ids` as
    `navmem eval --seed eval_seed` plays them (a memory env explores with that seed)."""
    success, spl = [], []
    for i in ids:
        obs, info = env.reset(seed=eval_seed, options={"episode": i})
        agent.reset(info["target"], navmem.episode_seed(eval_seed, i))
        step, ok = 0, True
        while True:
            obs, _, term, trunc, info = env.step(agent.act(obs, step, ok))
            step, ok = step + 1, info["last_action_success"]
            if term or trunc:
                break
        success.append(info["success"])
        spl.append(info["spl"])
    return 100 * np.mean(success), 100 * np.mean(spl)


def test_random_agent_through_the_env_equals_navmem_eval(cache_dir):
    ids = navmem.episode_ids("test", sample=60)
    env = navmem.ObjectNavEnv(split="test", observation="rgb", image_size=(8, 8),
                              cache_dir=cache_dir)
    for seed in (0, 1):
        success, spl = play_through_env(env, navmem.Agent("random"), ids, seed)
        figures = navmem.evaluate("random", split="test", sample=60, seed=seed,
                                  cache_dir=cache_dir)
        assert figures["overall"]["episodes"] == 60
        assert success == pytest.approx(figures["overall"]["success"], abs=1e-9)
        assert spl == pytest.approx(figures["overall"]["spl"], abs=1e-9)


@pytest.mark.parametrize("agent", ["baseline", "control"])
def test_no_memory_policy_through_the_env_equals_navmem_eval(agent, cache_dir):
    """The shipped baseline and the equal-budget control, each episode replayed action by
    action through the environment and scored from what it reports."""
    ids = navmem.episode_ids("test", sample=12)
    env = navmem.ObjectNavEnv(split="test", cache_dir=cache_dir)
    success, spl = play_through_env(env, navmem.Agent(agent), ids)
    figures = navmem.evaluate(agent, split="test", sample=12, cache_dir=cache_dir)
    assert success == pytest.approx(figures["overall"]["success"], abs=1e-9)
    assert spl == pytest.approx(figures["overall"]["spl"], abs=1e-9)


def test_evaluate_has_the_cli_json_layout(cache_dir):
    f = navmem.evaluate("random", split="val", seeds=2, sample=20, cache_dir=cache_dir)
    assert f["agent"] == "random" and f["split"] == "val" and f["seeds"] == [0, 1]
    assert set(f["overall"]) == {"episodes", "success", "spl", "episodes_l5", "success_l5",
                                 "spl_l5"}
    assert len(f["per_seed"]) == 2 and "std" in f and f["by_room_type"]


def test_agent_errors_are_named():
    with pytest.raises(ValueError, match='agent "walker"'):
        navmem.Agent("walker")
    with pytest.raises(ValueError, match="truth"):
        navmem.Agent("oracle")
    agent = navmem.Agent("baseline")
    with pytest.raises(ValueError, match="Unicorn"):
        agent.reset("Unicorn", 0)
    agent.reset("Fridge", 0)
    with pytest.raises(ValueError, match="shape"):
        agent.act({"features": np.zeros((3, 7, 7), np.float32)}, 0)
    with pytest.raises(ValueError, match="seeds 0"):
        navmem.evaluate("random", seeds=0)
    with pytest.raises(ValueError, match="sample of 0"):
        navmem.evaluate("random", sample=0)


def test_shipped_explorer_finds_more_objects_than_random_actions(cache_dir):
    """200 steps from the starts of shipped test episodes: the trained explorer (Eq. 1's
    policy) sees a larger share of the room's objects than uniformly random actions."""
    env = navmem.ExploreEnv(split="test", cache_dir=cache_dir)
    explorer = navmem.Explorer()
    rng = np.random.default_rng(0)
    found = {"explorer": [], "random": []}
    for i in navmem.episode_ids("test", sample=8):
        for who in found:
            obs, info = env.reset(options={"episode": i})
            explorer.reset(i)
            step, ok = 0, True
            while True:
                a = explorer.act(obs, step, ok) if who == "explorer" else int(rng.integers(6))
                obs, _, _, trunc, info = env.step(a)
                step, ok = step + 1, info["last_action_success"]
                if trunc:
                    break
            found[who].append(info["objects_found"])
    assert np.mean(found["explorer"]) > np.mean(found["random"]) + 0.05, found
