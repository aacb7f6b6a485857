"""The Gymnasium environments: spaces, determinism, check_env, errors."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import navmem

# Two test rooms keep feature building short (a room is encoded once per session).
ROOMS = ["FloorPlan26", "FloorPlan426"]


def test_make_and_reset_features(cache_dir):
    env = gymnasium.make("navmem/ObjectNav-v0", split="test", scenes=ROOMS, cache_dir=cache_dir)
    obs, info = env.reset(seed=0)
    assert set(obs) == {"features", "target", "target_embedding"}
    assert obs["features"].shape == (32, 7, 7) and obs["features"].dtype == np.float32
    assert obs["target_embedding"].shape == (50,)
    assert obs in env.observation_space
    assert info["scene"] in ROOMS and info["optimal_length"] >= 2
    assert env.unwrapped.categories[int(obs["target"])] == info["target"]


def test_generated_training_rooms_are_rooms_of_the_train_split(cache_dir):
    """A generated room (`navmem --train-rooms`) is a training room like the named ones."""
    env = navmem.ObjectNavEnv(split="train", scenes=["Gen-Bathroom-00003"], cache_dir=cache_dir)
    obs, info = env.reset(seed=0)
    assert info["scene"] == "Gen-Bathroom-00003" and obs in env.observation_space
    with pytest.raises(ValueError, match="Gen-Bathroom-00003 is not a room of the test split"):
        navmem.ObjectNavEnv(split="test", scenes=["Gen-Bathroom-00003"], cache_dir=cache_dir)


@pytest.mark.parametrize("observation", ["features", "rgbd"])
def test_check_env(observation, cache_dir):
    env = navmem.ObjectNavEnv(split="test", observation=observation, image_size=(32, 48),
                              scenes=ROOMS, cache_dir=cache_dir)
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=1)
    if observation == "rgbd":
        assert obs["rgb"].shape == (32, 48, 3) and obs["rgb"].dtype == np.uint8
        assert obs["depth"].shape == (32, 48) and obs["depth"].max() > 0


def test_render_is_the_rgb_view_whatever_the_observation(cache_dir):
    """Gymnasium's render mode does not depend on the observation (SB3's make_vec_env asks
    every environment for render_mode="rgb_array"): render() of a features environment is
    the RGB view an rgb environment observes in the same episode."""
    kw = dict(split="test", image_size=(32, 48), scenes=ROOMS, cache_dir=cache_dir,
              render_mode="rgb_array")
    feats = navmem.ObjectNavEnv(observation="features", **kw)
    rgb = navmem.ObjectNavEnv(observation="rgb", **kw)
    a, _ = feats.reset(seed=4)
    b, _ = rgb.reset(seed=4)
    for action in [0, 2, 0]:
        assert np.array_equal(feats.render(), b["rgb"])
        feats.step(action)
        b, *_ = rgb.step(action)
    frame = feats.render()
    assert frame.shape == (32, 48, 3) and frame.dtype == np.uint8
    check_env(feats)
    explore = navmem.ExploreEnv(observation="features", **kw)
    explore.reset(seed=0)
    assert explore.render().shape == (32, 48, 3)


def test_explore_check_env_and_reward(cache_dir):
    env = navmem.ExploreEnv(split="test", observation="rgb", image_size=(16, 16), scenes=ROOMS,
                            cache_dir=cache_dir)
    check_env(env, skip_render_check=True)
    env.reset(seed=3)
    total, steps, found = 0.0, 0, 0.0
    while True:
        _, r, term, trunc, info = env.step(steps % 3)  # ahead, left, right
        total += r
        steps += 1
        assert not term
        if trunc:
            break
    assert steps == 200
    # Eq. 1: +10 over all objects seen for the first time, -0.01 for the other steps.
    assert 0 < info["objects_found"] <= 1
    assert total > -2.0


def test_same_seed_same_episode_and_steps(cache_dir):
    def play(seed):
        env = navmem.ObjectNavEnv(split="test", scenes=ROOMS, cache_dir=cache_dir)
        obs, info = env.reset(seed=seed)
        out = [(info["scene"], info["target"], obs["features"].sum())]
        for a in [0, 1, 0, 2, 0, 3, 4, 0]:
            obs, r, term, trunc, info = env.step(a)
            out.append((r, term, trunc, info["last_action_success"], float(obs["features"].sum())))
            if term or trunc:
                break
        obs, info = env.reset()
        out.append((info["scene"], info["target"]))
        return out

    assert play(5) == play(5)
    assert play(5) != play(6)


def test_shipped_episode_is_the_one_navmem_eval_plays(cache_dir):
    env = navmem.ObjectNavEnv(split="test", observation="rgb", image_size=(8, 8),
                              cache_dir=cache_dir)
    assert env.num_episodes == 1000
    _, info = env.reset(options={"episode": 753})
    assert info["episode"] == 753
    ep = env.rooms.episode(753)
    assert (info["scene"], info["target"], info["optimal_length"]) == (
        ep["scene"], ep["target"], ep["optimal_length"])
    # Done at once: a failure (the start never sees the target), and the episode is over.
    _, r, term, trunc, info = env.step(5)
    assert term and not trunc and info["success"] is False and info["spl"] == 0.0
    assert r == pytest.approx(-0.01)
    with pytest.raises(ValueError, match="ended"):
        env.step(0)


def test_step_limit_truncates(cache_dir):
    env = navmem.ObjectNavEnv(split="test", observation="rgb", image_size=(8, 8), max_steps=3,
                              scenes=ROOMS, cache_dir=cache_dir)
    env.reset(seed=0)
    ends = [env.step(1)[2:4] for _ in range(3)]
    assert ends == [(False, False), (False, False), (False, True)]


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"split": "tset"}, "split"),
        ({"observation": "depth"}, "observation"),
        ({"scenes": ["FloorPlan1"], "split": "test"}, "FloorPlan1 is not a room of the test split"),
        ({"scenes": ["Kitchen9"]}, "Kitchen9"),
        ({"image_size": (0, 10), "observation": "rgb"}, "image size"),
        ({"image_size": (10,), "observation": "rgb"}, "image_size"),
        ({"max_steps": 0}, "max_steps"),
        ({"render_mode": "human"}, "render_mode"),
    ],
)
def test_bad_arguments_are_named_errors(kwargs, message, cache_dir):
    with pytest.raises(ValueError, match=message):
        navmem.ObjectNavEnv(cache_dir=cache_dir, **kwargs)


def test_bad_actions_and_episodes_are_named_errors(cache_dir):
    env = navmem.ObjectNavEnv(split="val", observation="rgb", image_size=(8, 8),
                              cache_dir=cache_dir)
    with pytest.raises(ValueError, match="reset"):
        env.step(0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action 6"):
        env.step(6)
    with pytest.raises(ValueError, match="action -1"):
        env.step(-1)
    with pytest.raises(ValueError, match="episode 1000"):
        env.reset(options={"episode": 1000})
    train = navmem.ObjectNavEnv(split="train", observation="rgb", image_size=(8, 8),
                                cache_dir=cache_dir)
    with pytest.raises(ValueError, match="0 shipped episodes"):
        train.reset(options={"episode": 0})
