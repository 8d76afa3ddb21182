import numpy as np
import pytest

from lerobot_tag.synthesis import masks
from lerobot_tag.synthesis.detect import box_area_fraction, format_phrases, threshold_schedule


def test_threshold_schedule_is_the_papers():
    assert threshold_schedule() == [0.35, 0.40, 0.45]
    assert threshold_schedule(0.3, 0.1, 2) == [0.3, 0.4]
    with pytest.raises(ValueError, match="max_attempts"):
        threshold_schedule(attempts=0)


def test_box_area_fraction_sums_and_clips():
    assert box_area_fraction(np.zeros((0, 4)), 10, 10) == 0.0
    assert box_area_fraction([[0, 0, 5, 2]], 10, 10) == pytest.approx(0.10)
    assert box_area_fraction([[0, 0, 5, 2], [5, 5, 10, 10]], 10, 10) == pytest.approx(0.35)
    assert box_area_fraction([[-5, -5, 20, 3]], 10, 10) == pytest.approx(0.30)  # clipped to the frame


def test_dilation_grows_by_two_pixels_with_a_5x5_kernel():
    m = np.zeros((2, 11, 11), bool)
    m[0, 5, 5] = True
    d = masks.dilate(m, 5)
    assert d[0].sum() == 25 and d[0, 3:8, 3:8].all()
    assert not d[1].any()
    assert (masks.dilate(m, 1) == m).all()
    with pytest.raises(ValueError):
        masks.dilate(m, 0)


def test_mask_image_roundtrip_and_fill():
    m = np.zeros((4, 5), bool)
    m[1:3, 2:4] = True
    img = masks.to_mask_image(m)
    assert img.shape == (4, 5, 3) and img.dtype == np.uint8 and set(np.unique(img)) == {0, 255}
    assert (masks.from_mask_image(img) == m).all()
    assert (masks.from_mask_image(np.moveaxis(img, -1, 0).astype(np.float32) / 255) == m).all()
    frames = np.full((1, 4, 5, 3), 200, np.uint8)
    filled = masks.fill(frames, m[None], masks.GRAY)
    assert (filled[0][m] == 128).all() and (filled[0][~m] == 200).all()


def test_format_phrases_for_grounding_dino():
    assert format_phrases(["Red Cube.", " robot arm "]) == "red cube . robot arm ."
    with pytest.raises(ValueError):
        format_phrases([" ", "."])


def test_region_scores_and_iou():
    from lerobot_tag.synthesis.metrics import mask_iou, region_scores

    rng = np.random.default_rng(0)
    ref = rng.integers(0, 255, (2, 20, 20, 3), dtype=np.uint8)
    mask = np.zeros((2, 20, 20), bool)
    mask[:, 5:10, 5:10] = True
    pred = ref.copy()
    pred[mask] = 0
    s = region_scores(pred, ref, mask)
    assert s["psnr_outside"] == float("inf") and s["psnr_inside"] < 10
    assert s["ssim_inside"] < s["ssim_outside"] <= 1.0
    assert region_scores(ref, ref, np.zeros_like(mask))["psnr_inside"] is None
    assert mask_iou(mask, mask) == 1.0 and mask_iou(mask, ~mask) == 0.0
    assert mask_iou(np.zeros_like(mask), np.zeros_like(mask)) is None
