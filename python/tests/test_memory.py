"""The map memory from Python: the navigation env with the exploration stage and hints,
the memory agent acting step by step on it (the figures of navmem eval), and MemoryGraph
built from an exploration of navmem/Explore-v0."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import navmem
from test_agents_eval import play_through_env


@pytest.fixture(scope="module")
def memory_env(cache_dir):
    return navmem.ObjectNavEnv(split="test", memory=True, cache_dir=cache_dir)


def test_the_memory_agent_through_the_memory_env_equals_navmem_eval(memory_env, cache_dir):
    ids = navmem.episode_ids("test", sample=12)
    agent = navmem.Agent("memory")
    assert agent.num_hints == 3
    for seed in (0, 1):
        success, spl = play_through_env(memory_env, agent, ids, seed)
        figures = navmem.evaluate("memory", split="test", sample=12, seed=seed, alone=True,
                                  cache_dir=cache_dir)
        assert figures["overall"]["episodes"] == 12
        assert success == pytest.approx(figures["overall"]["success"], abs=1e-9)
        assert spl == pytest.approx(figures["overall"]["spl"], abs=1e-9)


def test_memory_observations_carry_the_hints_of_the_episode_memory(memory_env):
    space = memory_env.observation_space
    c, h, w = memory_env.rooms.feature_shape
    assert space["hints"].shape == (3, c, h, w)
    i = navmem.episode_ids("test", sample=12)[3]
    obs, info = memory_env.reset(seed=0, options={"episode": i})
    assert space.contains(obs)
    graph = memory_env.memory
    assert graph is not None and graph.target == info["target"]
    assert graph.num_nodes == 201  # the start and one node per exploration step
    nodes = info["hint_nodes"]
    for k, n in enumerate(nodes):
        np.testing.assert_array_equal(obs["hints"][k], graph.node_features(int(n)))
    # The env's hints are the graph's hints for the current view.
    expected = [nxt for (_, _, nxt, _) in graph.hints(obs["features"], k=3)]
    assert list(nodes) == expected
    # The same seed explores the same way; another seed differs somewhere.
    again, _ = memory_env.reset(seed=0, options={"episode": i})
    np.testing.assert_array_equal(again["hints"], obs["hints"])
    assert memory_env.memory.actions == graph.actions
    memory_env.reset(seed=1, options={"episode": i})
    assert memory_env.memory.actions != graph.actions


def test_memory_env_passes_check_env(cache_dir):
    env = gymnasium.make("navmem/ObjectNav-v0", split="val", memory=True, max_steps=5,
                         cache_dir=cache_dir)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=3)
    assert "hints" in obs and env.unwrapped.memory.num_nodes == 201


def test_plain_env_has_no_memory(cache_dir):
    env = navmem.ObjectNavEnv(split="val", cache_dir=cache_dir)
    obs, _ = env.reset(seed=0)
    assert "hints" not in obs and env.memory is None


def test_memory_errors_are_named(memory_env, cache_dir):
    with pytest.raises(ValueError, match="hints 0"):
        navmem.ObjectNavEnv(split="val", memory=True, hints=0, cache_dir=cache_dir)
    with pytest.raises(ValueError, match="single env"):
        gymnasium.make_vec("navmem/ObjectNav-v0", num_envs=2, memory=True,
                           vectorization_mode="vector_entry_point", cache_dir=cache_dir)
    agent = navmem.Agent("memory")
    agent.reset("Fridge", 0)
    c, h, w = memory_env.rooms.feature_shape
    features = np.zeros((c, h, w), np.float32)
    with pytest.raises(ValueError, match="hints"):
        agent.act({"features": features}, 0)
    with pytest.raises(ValueError, match=rf"hints of shape \(2, {c}, {h}, {w}\)"):
        agent.act({"features": features, "hints": np.zeros((2, c, h, w), np.float32)}, 0)


def explore(cache_dir, episode):
    """The shipped explorer's 200 steps in navmem/Explore-v0 from a shipped test episode's
    start: the views (N x C x H x W), the actions and whether each succeeded."""
    env = navmem.ExploreEnv(split="test", cache_dir=cache_dir)
    explorer = navmem.Explorer()
    obs, _ = env.reset(options={"episode": episode})
    explorer.reset(episode)
    views, actions, success = [obs["features"]], [], []
    ok = True
    while True:
        a = explorer.act(obs, len(actions), ok)
        obs, _, _, trunc, info = env.step(a)
        ok = info["last_action_success"]
        views.append(obs["features"])
        actions.append(a)
        success.append(ok)
        if trunc:
            break
    return np.stack(views), actions, success


def test_memory_graph_from_an_exploration(cache_dir):
    i = navmem.episode_ids("test", sample=12)[0]
    target = navmem.ObjectNavEnv(split="test", cache_dir=cache_dir).rooms.episode(i)["target"]
    views, actions, success = explore(cache_dir, i)
    graph = navmem.MemoryGraph(views, actions, success, target)
    n = len(views)
    assert graph.num_nodes == n and graph.actions == actions
    assert graph.target == target and 0 <= graph.target_node < n
    scores = graph.target_scores
    assert scores.shape == (n,) and int(np.argmax(scores)) == graph.target_node
    edges = graph.edges()
    temporal = {(a, b) for a, b, kind in edges if kind == "temporal"}
    assert temporal == {(j, j + 1) for j in range(n - 1)}
    assert sum(kind == "shortcut" for _, _, kind in edges) == graph.shortcut_count
    # Every route ends at the target node and walks along edges.
    joined = {(a, b) for a, b, _ in edges} | {(b, a) for a, b, _ in edges}
    for start in (0, n // 2, n - 1):
        route = graph.route(start)
        assert route[0] == start and route[-1] == graph.target_node
        assert all((u, v) in joined for u, v in zip(route, route[1:]))
    # A node's own view relocalises to it (or to a node S_f finds the same place).
    np.testing.assert_array_equal(graph.node_features(17), views[17])
    top = graph.relocalize(views[17], k=5)
    assert len(top) == 5 and all(a[1] >= b[1] for a, b in zip(top, top[1:]))
    assert 17 in [node for node, _ in top]
    hints = graph.hints(views[17], k=3)
    assert len(hints) == 3
    for cand, _, nxt, length in hints:
        route = graph.route(cand)
        assert nxt == (route[1] if len(route) > 1 else cand) and length >= 0


def test_memory_graph_errors_are_named(memory_env):
    c, h, w = memory_env.rooms.feature_shape
    views = np.zeros((3, c, h, w), np.float32)
    with pytest.raises(ValueError, match=rf"shape \(3, {c}, {h}\)"):
        navmem.MemoryGraph(views[:, :, :, 0], [0, 0], [True, True], "Fridge")
    with pytest.raises(ValueError, match="Unicorn"):
        navmem.MemoryGraph(views, [0, 0], [True, True], "Unicorn")
    with pytest.raises(ValueError, match="action"):
        navmem.MemoryGraph(views, [0, 9], [True, True], "Fridge")
    with pytest.raises(ValueError):
        navmem.MemoryGraph(views, [0], [True], "Fridge")  # 3 views need 2 actions
    graph = navmem.MemoryGraph(views, [0, 0], [True, True], "Fridge")
    with pytest.raises(IndexError, match="node 3"):
        graph.route(3)
    with pytest.raises(ValueError, match="shape"):
        graph.relocalize(np.zeros((c + 1, h, w), np.float32))
