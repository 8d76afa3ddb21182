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
            np.testing.assert_array_equal(obs["pixels"][naming.background_key(cam)], env._render(cam, movable))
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


@pytest.mark.parametrize("perturbation", ["none", "noise"])
def test_inpainted_background_is_the_first_frame_inpainted(make_tag_env, perturbation):
    """--env.background_source=telea: the first frame with the movable pixels (dilated 5x5) inpainted, the
    real robot's background; untouched elsewhere, closer to the exact background than the frame itself, and
    the rest of the episode (cameras, noise draws) exactly as with the exact background."""
    from lerobot_tag.synthesis.inpaint import make_inpainter
    from lerobot_tag.synthesis.masks import dilate

    kw = dict(task="reach", num_distractors=3, background=True, image_size=64, perturbation=perturbation)
    exact_env, telea_env = make_tag_env(**kw), make_tag_env(**kw, background_source="telea")
    for seed in range(2):
        exact, _ = exact_env.reset(seed=seed)
        telea, _ = telea_env.reset(seed=seed)
        for cam in CAMS:
            frame, bg = telea["pixels"][cam], telea["pixels"][naming.background_key(cam)]
            assert np.array_equal(frame, exact["pixels"][cam])
            movable = dilate(np.isin(telea_env.segmentation(cam), telea_env.movable_geoms()), 5)
            assert movable.any()
            if perturbation == "none":  # the inpainter's input is the camera's first frame
                assert np.array_equal(bg[~movable], frame[~movable])
                assert np.array_equal(bg, make_inpainter("telea").inpaint(frame[None], movable[None])[0])
            else:  # a photo of its own: the same scene under another draw of the sensor noise (sigma 6)
                diff = np.abs(bg[~movable].astype(int) - frame[~movable])
                assert 0 < diff.mean() < 12
            truth = exact["pixels"][naming.background_key(cam)].astype(float)
            err_bg = np.abs(bg[movable] - truth[movable]).mean()
            err_frame = np.abs(frame[movable] - truth[movable]).mean()
            assert err_bg < err_frame, (cam, err_bg, err_frame)
        step = np.array([0.3, -0.2, -0.5, 1.0], dtype=np.float32)
        a, *_ = exact_env.step(step)
        b, *_ = telea_env.step(step)
        for cam in CAMS:
            assert np.array_equal(a["pixels"][cam], b["pixels"][cam])
    with pytest.raises(ValueError, match="background_source='blur' is unknown.*telea or ns"):
        make_tag_env(background=True, background_source="blur")
