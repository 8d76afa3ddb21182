"""The shared perturbation code: the draw stream the committed tag_clutter results were made with, and
each reset starting from the model's defaults."""

import json

import numpy as np
import pytest

from lerobot_tag.envs.perturbations import Draws

# Draws.draw(default_rng([5, 1]), strength 1), as the code before the tag_libero refactor drew them
# (numpy's PCG64 stream, stable across installs); the rendered frames were checked bit for bit then.
PINNED = {
    "cam_shift": [0.06580900328973148, -0.008783195043572079, 0.04701128264210757],
    "look_shift": [0.031653764584297174, 0.006069908656755043, 0.0010377733721895542],
    "fovy_shift": -2.8977885479310874,
    "light_gain": 0.4521220165542319,
    "light_tint": [0.9920060538012072, 1.197035532541252, 1.150171523783884],
    "light_tilt": [0.6603946295398984, -0.09570159981236803],
    "table_rgb": [0.1943301884502288, 0.4704849860907171, 0.5172328233473291],
    "floor_rgb": [0.20273041843020403, 0.26128195332848625, 0.263149345872703],
    "table_swap": False,
}


def test_draws_are_the_committed_stream():
    d = Draws.draw(np.random.default_rng([5, 1]), 1.0)
    for name, value in PINNED.items():
        np.testing.assert_allclose(getattr(d, name), value, rtol=1e-13, atol=0, err_msg=name)


def test_strength_scales_the_shifts_not_the_colours():
    full, half = (Draws.draw(np.random.default_rng([5, 1]), s) for s in (1.0, 0.5))
    np.testing.assert_allclose(half.cam_shift, full.cam_shift / 2)
    np.testing.assert_allclose(np.log(half.light_gain), np.log(full.light_gain) / 2)
    np.testing.assert_array_equal(half.table_rgb, full.table_rgb)


@pytest.mark.parametrize("seed", [0, 7])  # 7 swaps the table to the checker material, 0 does not
def test_a_reset_without_perturbation_restores_every_default(make_tag_env, seed):
    env = make_tag_env(task="reach", perturbation="camera,lighting,texture", image_size=48)
    m = env.model
    fields = ("cam_pos", "cam_quat", "light_diffuse", "light_dir", "geom_matid", "mat_rgba")
    before = {f: getattr(m, f).copy() for f in fields}
    env.reset(seed=seed)
    assert all(not np.array_equal(getattr(m, f), before[f]) for f in ("cam_pos", "light_diffuse", "mat_rgba"))
    env.suites = frozenset()
    env.reset(seed=seed)
    for f in fields:
        np.testing.assert_array_equal(getattr(m, f), before[f], err_msg=f)


def test_reset_info_and_metrics_row_report_what_was_drawn(make_tag_env, tmp_path):
    metrics = tmp_path / "m.jsonl"
    env = make_tag_env(
        task="reach", perturbation="camera,layout,noise", image_size=48, metrics_path=str(metrics), episode_length=2
    )
    base_pos = env.targets.camera_pose.pos
    _, info = env.reset(seed=3)
    drawn = info["perturbation"]
    cam = env.targets.camera
    # the reported shift is the one the model's camera received
    np.testing.assert_allclose(env.model.cam_pos[cam] - base_pos, [drawn["cam_dx"], drawn["cam_dy"], drawn["cam_dz"]])
    assert drawn["fovy"] == pytest.approx(float(env.model.cam_fovy[cam]))
    assert drawn["episode_seed"] == env._episode_seed
    assert 0 < drawn["layout_spread"] < 1 and drawn["noise_sigma"] == pytest.approx(6.0)
    assert "light_gain" not in drawn  # lighting is off
    for _ in range(2):
        _, _, _, _, step_info = env.step(np.zeros(4))
    assert "perturbation" not in step_info  # reported once, at the reset, as tag_libero does
    (row,) = [json.loads(line) for line in metrics.read_text().splitlines()]
    assert row["perturbation"] == drawn


def test_no_perturbation_reports_nothing(make_tag_env):
    env = make_tag_env(task="reach", image_size=48)
    _, info = env.reset(seed=3)
    assert "perturbation" not in info
