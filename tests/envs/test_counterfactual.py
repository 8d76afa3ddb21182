"""Counterfactual streams are exact: hiding geoms removes precisely their pixels."""

import numpy as np
import pytest

from lerobot_tag import naming

from .conftest import seeded_actions

CAMS = ("front", "wrist")


def _rollout(env, seed, steps):
    obs, _ = env.reset(seed=seed)
    for a in seeded_actions(seed, steps):
        a[2] = -abs(a[2])  # head down so the wrist camera sees blocks
        obs, *_ = env.step(a)
    return obs


@pytest.mark.parametrize("perturbation", ["none", "all"])
@pytest.mark.parametrize("task", ["reach", "pick_place_lookalike"])
def test_erased_differs_exactly_inside_target_mask(make_tag_env, task, perturbation):
    env = make_tag_env(
        task=task, num_distractors=5, erased=True, target_mask=True, perturbation=perturbation, image_size=96
    )
    seen = 0
    for seed in range(4):
        px = _rollout(env, seed, steps=4)["pixels"]
        for cam in CAMS:
            changed = (px[cam] != px[naming.erased_key(cam)]).any(axis=-1)
            mask = px[naming.target_mask_key(cam)]
            assert mask.dtype == np.uint8 and set(np.unique(mask)) <= {0, 255}
            assert (mask[..., 0] == mask[..., 1]).all() and (mask[..., 0] == mask[..., 2]).all()
            np.testing.assert_array_equal(changed, mask[..., 0] == 255)
            seen += int(changed.sum() > 0)
    assert seen >= 4, "the target should be visible in most frames"


def test_background_has_no_movable_or_robot_pixels(make_tag_env):
    env = make_tag_env(task="pick_place", num_distractors=6, background=True, image_size=96)
    movable = env.movable_geoms()
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        for cam in CAMS:
            visible = env.segmentation(cam)
            assert np.isin(visible, env.ids.object_geoms).any() or cam == "wrist"
            assert np.isin(visible, env.ids.robot_geoms).any()
            seg = env.segmentation(cam, hidden=movable)
            assert not np.isin(seg, movable).any()
            # The table and the place zone (static scene) stay.
            assert np.isin(seg, [env.ids.table_geom, env.ids.zone_geom]).any()
            # The stream is exactly that rendering, made at reset and repeated every step.
            np.testing.assert_array_equal(
                obs["pixels"][naming.background_key(cam)], env._render(cam, movable)
            )
        bg0 = obs["pixels"][naming.background_key("front")]
        obs, *_ = env.step(np.array([1.0, 0.5, -1.0, 1.0], dtype=np.float32))
        np.testing.assert_array_equal(obs["pixels"][naming.background_key("front")], bg0)


def test_streams_are_off_by_default(make_tag_env):
    env = make_tag_env(task="reach")
    obs, _ = env.reset(seed=0)
    assert set(obs["pixels"]) == {"front", "wrist"}
    assert set(env.observation_space["pixels"].spaces) == {"front", "wrist"}


def test_stream_cameras_limit_streams(make_tag_env):
    env = make_tag_env(task="reach", erased=True, background=True, stream_cameras=("front",))
    obs, _ = env.reset(seed=0)
    assert set(obs["pixels"]) == {"front", "wrist", "front_erased", "front_background"}
    assert obs["pixels"].keys() == env.observation_space["pixels"].spaces.keys()
