"""Retry, rejection, drop and cache logic of ``CounterfactualSynthesizer`` on controlled detections."""

import json

import numpy as np

from lerobot_tag.synthesis.inpaint import make_inpainter
from lerobot_tag.synthesis.parse import ROBOT_PHRASE, InstructionCache
from lerobot_tag.synthesis.pipeline import CounterfactualSynthesizer, PipelineSettings
from lerobot_tag.synthesis.toy_dataset import render_episode

H, W = 48, 64
BIG = [[0, 0, 40, 30]]  # 1200 / 3072 = 39% of the frame -> rejected
SMALL = [[10, 10, 18, 18]]  # 64 / 3072 = 2%


def frames(t=4):
    return render_episode(t, H, W, seed=0)[0]


def make(scripted, detector, verifier=None, parser=None, cache=None, backend="telea", **settings):
    return CounterfactualSynthesizer(
        parser=parser or scripted.Parser(),
        detector=detector,
        tracker=scripted.Tracker(),
        inpainter=make_inpainter(backend),
        verifier=verifier or scripted.Verifier(),
        settings=PipelineSettings(**settings),
        cache=cache,
    )


def outcomes(stream):
    return [(a.threshold, a.outcome) for a in stream.attempts]


def test_area_rejection_retries_with_a_higher_threshold(scripted):
    det = scripted.Detector({0.35: BIG, 0.40: SMALL})
    res = make(scripted, det).erase("front", frames(), "red block")
    assert res.record.ok
    assert outcomes(res.record) == [(0.35, "area_rejected"), (0.40, "accepted")]
    assert res.record.attempts[0].box_area_fraction > 0.15
    assert [c[1] for c in det.calls] == [0.35, 0.40]


def test_area_limit_is_configurable(scripted):
    det = scripted.Detector({0.35: BIG})
    res = make(scripted, det, max_area_fraction=0.5).erase("front", frames(), "red block")
    assert outcomes(res.record) == [(0.35, "accepted")]


def test_masks_are_tracked_boxes_dilated_by_the_kernel(scripted):
    res = make(scripted, scripted.Detector({0.35: SMALL})).erase("front", frames(3), "red block")
    m = res.masks
    assert m.shape == (3, H, W) and m.dtype == bool
    # box pixels 10..17 -> 8x8; 5x5 dilation adds 2 on each side -> 12x12
    assert m[0].sum() == 144 and m[0, 8:20, 8:20].all()
    assert res.record.attempts[0].mask_area_fraction == round(144 / (H * W), 6)
    # inpainting changed only masked pixels
    src = frames(3)
    assert (res.frames[~m] == src[~m]).all() and (res.frames[m] != src[m]).any()


def test_verification_failures_retry_from_detection_then_pass(scripted):
    det = scripted.Detector({}, default=SMALL)
    ver = scripted.Verifier(failures=2)
    res = make(scripted, det, verifier=ver).erase("front", frames(), "red block")
    assert res.record.ok and ver.calls == 3
    assert outcomes(res.record) == [
        (0.35, "verification_failed"),
        (0.40, "verification_failed"),
        (0.45, "accepted"),
    ]
    assert res.record.attempts[0].verdict["target_visible"] is True


def test_episode_dropped_after_three_failed_attempts(scripted):
    det = scripted.Detector({}, default=SMALL)
    synth = make(scripted, det, verifier=scripted.Verifier(failures=99))
    result = synth.run_episode(7, "pick up the red block", {"observation.images.front": frames()}, streams=("erased",))
    rep = result.report
    assert not rep.kept and "all 3 attempts failed" in rep.drop_reason
    assert len(rep.streams[0].attempts) == 3 and result.erased == {} and result.masks == {}
    d = rep.to_dict()
    json.dumps(d)  # serialisable
    assert d["streams"][0]["attempts"][2]["threshold"] == 0.45


def test_nothing_detected_stops_early(scripted):
    det = scripted.Detector({})
    res = make(scripted, det).erase("front", frames(), "red block")
    assert not res.record.ok and outcomes(res.record) == [(0.35, "no_detection")]
    assert len(det.calls) == 1


def test_background_lists_objects_and_always_the_robot(scripted):
    det = scripted.Detector({}, default=SMALL)
    parser = scripted.Parser(objects=["green block", "blue cup"])
    res = make(scripted, det, parser=parser).background("front", frames()[0])
    assert res.record.ok and res.frames.shape == (1, H, W, 3)
    assert det.calls[0][0] == ["green block", "blue cup", ROBOT_PHRASE]
    assert res.record.stream == "background"


def test_background_has_its_own_area_limit(scripted):
    det = scripted.Detector({}, default=BIG)
    synth = make(scripted, det, background_max_area_fraction=0.5)
    assert synth.background("front", frames()[0]).record.ok
    assert not synth.erase("front", frames(), "red block").record.ok


def test_mask_only_modes_fill_the_same_masks(scripted):
    src = frames(2)
    gray = make(scripted, scripted.Detector({0.35: SMALL}), backend="gray_mask").erase("front", src, "x")
    black = make(scripted, scripted.Detector({0.35: SMALL}), backend="black_mask").erase("front", src, "x")
    assert (gray.masks == black.masks).all()
    assert (gray.frames[gray.masks] == 128).all() and (black.frames[black.masks] == 0).all()
    assert (gray.frames[~gray.masks] == src[~gray.masks]).all()


def test_instruction_cache_parses_each_instruction_once(scripted, tmp_path):
    path = tmp_path / "cache.json"
    parser = scripted.Parser(description="red block")
    synth = make(scripted, scripted.Detector({}, default=SMALL), parser=parser, cache=InstructionCache(path))
    cam = {"observation.images.front": frames()}
    r1 = synth.run_episode(0, "Pick up the red block", cam).report
    r2 = synth.run_episode(1, "  pick up   the RED block ", cam).report
    assert parser.calls == 1
    assert (r1.description_from_cache, r2.description_from_cache) == (False, True)
    assert json.loads(path.read_text()) == {"pick up the red block": "red block"}
    # a new process reads the file back
    assert InstructionCache(path).get("pick up the red block") == "red block"


def test_failed_parse_is_not_cached_and_drops(scripted, tmp_path):
    parser = scripted.Parser(description="")
    cache = InstructionCache(tmp_path / "c.json")
    synth = make(scripted, scripted.Detector({}, default=SMALL), parser=parser, cache=cache)
    rep = synth.run_episode(0, "do something", {"observation.images.front": frames()}).report
    assert not rep.kept and "target parsing" in rep.drop_reason
    assert cache.get("do something") is None and not (tmp_path / "c.json").exists()


def test_corrupt_cache_file_names_the_fix(tmp_path):
    p = tmp_path / "c.json"
    p.write_text("{not json")
    try:
        InstructionCache(p)
    except ValueError as e:
        assert "fix or delete it" in str(e)
    else:
        raise AssertionError("expected ValueError")


def test_stage_fps_is_reported(scripted):
    synth = make(scripted, scripted.Detector({}, default=SMALL))
    synth.run_episode(0, "pick", {"observation.images.front": frames()})
    fps = synth.stage_fps()
    assert {"parse", "detect", "track", "inpaint", "verify"} <= set(fps) and all(v > 0 for v in fps.values())
    assert isinstance(np.float64(fps["inpaint"]), float)


def test_max_boxes_tracks_the_best_boxes_but_area_uses_all(scripted):
    class Scored:
        def detect(self, image, phrases, threshold):
            from lerobot_tag.synthesis.components import Detections

            boxes = np.array([[0, 0, 4, 4], [20, 20, 28, 28], [40, 30, 44, 34]], np.float32)
            return Detections(boxes, np.array([0.5, 0.9, 0.6], np.float32), ["a", "b", "c"])

    seen = []

    class Spy(scripted.Tracker):
        def track(self, frames, boxes, prompt_frame=0):
            seen.append(np.asarray(boxes).tolist())
            return super().track(frames, boxes, prompt_frame)

    synth = make(scripted, Scored(), max_boxes=2)
    synth.tracker = Spy()
    res = synth.erase("front", frames(), "x")
    assert res.record.attempts[0].num_boxes == 3
    assert res.record.attempts[0].box_area_fraction == round((16 + 64 + 16) / (H * W), 6)
    assert seen == [[[20, 20, 28, 28], [40, 30, 44, 34]]]


def test_auto_prompt_frame_picks_the_most_confident_detection(scripted):
    from lerobot_tag.synthesis.components import Detections

    src = frames(7)
    for i, f in enumerate(src):
        f[0, 0, 0] = i  # tag each frame so the detector knows which one it sees

    class SeesTargetLate:
        def detect(self, image, phrases, threshold):
            i = int(image[0, 0, 0])
            score = {4: 0.6, 6: 0.8}.get(i)  # hidden until frame 4, clearest at frame 6
            if score is None:
                return Detections()
            return Detections(np.array(SMALL, np.float32), np.array([score], np.float32), ["x"])

    seen = []

    class Spy(scripted.Tracker):
        def track(self, frames, boxes, prompt_frame=0):
            seen.append(prompt_frame)
            return super().track(frames, boxes, prompt_frame)

    synth = make(scripted, SeesTargetLate(), prompt_frame=-1, prompt_candidates=4)  # frames 0, 2, 4, 6
    synth.tracker = Spy()
    res = synth.erase("front", src, "x")
    assert res.record.ok and seen == [6] and res.record.attempts[0].prompt_frame == 6
    # the paper's fixed frame 0 finds nothing here
    assert not make(scripted, SeesTargetLate()).erase("front", src, "x").record.ok
