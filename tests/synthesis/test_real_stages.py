"""The real transformers stages with tiny random models (real classes, saved and reloaded offline)."""

import numpy as np
import pytest

from lerobot_tag.synthesis.detect import GroundingDinoDetector, box_area_fraction
from lerobot_tag.synthesis.inpaint import make_inpainter
from lerobot_tag.synthesis.parse import VLMTargetParser, clean_phrase, parse_object_list, second_half_indices
from lerobot_tag.synthesis.pipeline import CounterfactualSynthesizer, PipelineSettings
from lerobot_tag.synthesis.report import Verdict
from lerobot_tag.synthesis.toy_dataset import render_episode
from lerobot_tag.synthesis.track import Sam2VideoTracker
from lerobot_tag.synthesis.verify import VLMVerifier, parse_verdict
from lerobot_tag.synthesis.vlm import QwenVLM

H, W = 48, 64


@pytest.fixture(scope="module")
def video():
    return render_episode(5, H, W, seed=1)[0]


@pytest.fixture(scope="module")
def vlm(tiny_dirs):
    return QwenVLM(tiny_dirs["vlm"], max_new_tokens=8)


def test_grounding_dino_thresholds_filter_monotonically(tiny_dirs, video):
    det = GroundingDinoDetector(tiny_dirs["detector"])
    counts = []
    for thr in (0.35, 0.40, 0.45, 0.95):
        d = det.detect(video[0], ["red block"], thr)
        assert d.boxes.shape == (len(d), 4) and len(d.scores) == len(d) == len(d.labels)
        assert (d.scores >= thr).all()
        assert (d.boxes[:, 0] >= -1).all() and (d.boxes[:, 2] <= W + 1).all()
        assert 0 <= box_area_fraction(d.boxes, H, W)
        counts.append(len(d))
    assert counts == sorted(counts, reverse=True)


def test_sam2_tracks_each_box_and_merges(tiny_dirs, video):
    tracker = Sam2VideoTracker(tiny_dirs["tracker"])
    boxes = np.array([[5, 5, 20, 20], [30, 10, 50, 30]], np.float32)
    m = tracker.track(video, boxes)
    assert m.shape == (5, H, W) and m.dtype == bool
    one = tracker.track(video, boxes[:1])
    assert (m | one == m).all()  # the union contains each object's mask
    # a prompt in the middle of the episode is tracked backwards too: every frame gets an output
    mid = tracker.track(video, boxes, prompt_frame=2)
    assert mid.shape == m.shape
    assert not tracker.track(video, np.zeros((0, 4))).any()
    with pytest.raises(ValueError, match="prompt_frame"):
        tracker.track(video, boxes, prompt_frame=9)


def test_qwen3_vl_parser_and_verifier_run(vlm, video):
    parser = VLMTargetParser(vlm)
    desc = parser.describe_target("pick up the red block", [video[3], video[4]])
    assert isinstance(desc, str) and desc == clean_phrase(desc)
    assert isinstance(parser.list_foreground(video[0]), list)
    verdict = VLMVerifier(vlm, num_frames=2).verify_erased(list(video), "red block")
    assert isinstance(verdict, Verdict) and verdict.raw is not None
    # random weights give no readable yes/no answers: the verifier must fail them, never pass
    if verdict.target_visible is None or verdict.scene_damaged is None:
        assert not verdict.passed and verdict.reason == "unreadable verifier answer"


def test_real_components_drop_an_episode_that_never_verifies(tiny_dirs, vlm, video):
    """Real detector, tracker, inpainter and verifier in the loop. The tiny VLM's answers are pinned
    (a known phrase; the verdict "target still visible") so the outcome is deterministic: the episode is
    retried with 0.35, 0.40, 0.45 (or stops early if nothing is detected) and dropped."""
    synth = CounterfactualSynthesizer(
        parser=VLMTargetParser(vlm),
        detector=GroundingDinoDetector(tiny_dirs["detector"]),
        tracker=Sam2VideoTracker(tiny_dirs["tracker"]),
        inpainter=make_inpainter("telea"),
        verifier=VLMVerifier(vlm, num_frames=2),
        settings=PipelineSettings(max_area_fraction=1.0, max_boxes=2),
    )
    synth.parser.describe_target = lambda instruction, frames: "red block"  # a phrase the tiny vocab knows
    synth.verifier.vlm.ask = lambda images, prompt, max_new_tokens=None: "target_visible: yes, scene_damaged: no"
    rep = synth.run_episode(0, "pick up the red block", {"observation.images.front": video}, streams=("erased",)).report
    assert not rep.kept
    att = rep.streams[0].attempts
    assert [a.threshold for a in att] == [0.35, 0.40, 0.45][: len(att)]
    assert att[0].outcome in {"verification_failed", "no_detection", "area_rejected"}
    if att[0].outcome == "verification_failed":
        assert att[0].mask_area_fraction is not None and att[0].verdict["target_visible"] is True


def test_parse_helpers():
    assert second_half_indices(10, 4) == [5, 6, 8, 9]
    assert second_half_indices(1, 4) == [0]
    assert clean_phrase('The target is: "Red Diamond Card".\nbecause...') == "red diamond card"
    assert clean_phrase("- a blue cup") == "blue cup"
    assert parse_object_list("1. green block\n2. blue cup, green block\n") == ["green block", "blue cup"]


def test_verdict_parsing():
    assert parse_verdict('{"target_visible": "no", "scene_damaged": "no"}').passed
    v = parse_verdict('```json\n{"target_visible": "yes", "scene_damaged": "no"}\n```')
    assert not v.passed and v.target_visible and "visible" in v.reason
    assert not parse_verdict("target_visible: no\nscene_damaged: yes").passed
    assert parse_verdict("No. No.").passed
    bad = parse_verdict("I cannot tell")
    assert not bad.passed and bad.reason == "unreadable verifier answer"
