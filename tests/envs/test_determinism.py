"""Seeds reproduce episodes exactly, perturbations included."""

import numpy as np
import pytest

from lerobot_tag.envs.perturbations import SUITES

from .conftest import seeded_actions


def _trace(env, seed, steps=6):
    obs, _ = env.reset(seed=seed)
    frames = [obs["pixels"]["front"], obs["pixels"]["wrist"]]
    states = [obs["agent_pos"]]
    for a in seeded_actions(seed, steps):
        obs, *_ = env.step(a)
        frames += [obs["pixels"]["front"], obs["pixels"]["wrist"]]
        states.append(obs["agent_pos"])
    return env.task_description, np.stack(frames), np.stack(states)


@pytest.mark.parametrize("perturbation", ["none", "all"])
def test_same_seed_same_episode(make_tag_env, perturbation):
    a = make_tag_env(task="pick_place", perturbation=perturbation, image_size=64)
    b = make_tag_env(task="pick_place", perturbation=perturbation, image_size=64)
    for seed in (3, 11):
        ta, fa, sa = _trace(a, seed)
        tb, fb, sb = _trace(b, seed)
        assert ta == tb
        np.testing.assert_array_equal(fa, fb)
        np.testing.assert_array_equal(sa, sb)
    # Re-using one env in another order changes nothing either.
    np.testing.assert_array_equal(_trace(a, 3)[1], _trace(b, 3)[1])


def test_different_seeds_differ(make_tag_env):
    env = make_tag_env(task="reach", image_size=64)
    first = [_trace(env, s, steps=0)[1][0] for s in range(4)]
    assert all(not np.array_equal(first[0], f) for f in first[1:])


def test_each_suite_changes_the_view_but_not_the_layout(make_tag_env):
    plain = make_tag_env(task="pick_place", image_size=64)
    plain.reset(seed=5)
    layout = plain.layout
    front = plain.render()
    for suite in SUITES:
        env = make_tag_env(task="pick_place", perturbation=suite, image_size=64)
        env.reset(seed=5)
        assert not np.array_equal(env.render(), front) or suite == "noise", suite
        if suite != "layout":
            np.testing.assert_array_equal(env.layout.positions, layout.positions)
            assert env.task_description == plain.task_description


def test_render_is_the_front_view_the_policy_saw(make_tag_env):
    env = make_tag_env(task="reach", perturbation="noise", image_size=48)
    obs, _ = env.reset(seed=3)
    np.testing.assert_array_equal(env.render(), obs["pixels"]["front"])
    obs, *_ = env.step(np.array([1.0, 0.0, 0.0, 1.0], dtype=np.float32))
    frame = env.render()
    np.testing.assert_array_equal(frame, obs["pixels"]["front"])
    frame[:] = 0  # a copy: writing to it leaves the env alone
    assert env.render().any()
