"""The per-episode loop: parse -> detect -> track -> inpaint -> verify, with the paper's retries.

Attempt ``i`` (0-based) detects with threshold ``initial + i * step``. An attempt fails when the boxes
cover more than ``max_area_fraction`` of the frame (area rejection) or when the verifier rejects the
inpainted result; the next attempt then runs with the stricter threshold. After ``max_attempts``
failures the stream fails and the episode is dropped. When nothing is detected at all, the loop stops
early: a higher threshold can only keep fewer boxes, so retrying cannot help.

With target masks given (``--masks=dataset``) the erased stream skips detection and tracking: the masks
are dilated, inpainted and verified once; a rejected result is not retried, since nothing would change.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from . import masks as mask_ops
from .components import Detections, Detector, Inpainter, TargetParser, Tracker, Verifier
from .detect import (
    INITIAL_THRESHOLD,
    MAX_AREA_FRACTION,
    THRESHOLD_STEP,
    box_area_fraction,
    threshold_schedule,
)
from .parse import InstructionCache, second_half_indices, with_robot
from .report import AttemptRecord, EpisodeReport, StreamRecord, Verdict
from .verify import sample_indices


@dataclass
class PipelineSettings:
    initial_threshold: float = INITIAL_THRESHOLD
    threshold_step: float = THRESHOLD_STEP
    max_attempts: int = 3
    max_area_fraction: float = MAX_AREA_FRACTION
    background_max_area_fraction: float = MAX_AREA_FRACTION
    dilation_kernel: int = 5
    prompt_frame: int = 0  # -1: detect on ``prompt_candidates`` spread frames, prompt on the best one
    prompt_candidates: int = 4
    parse_frames: int = 4
    max_boxes: int = 0  # keep only the highest-scoring boxes (0: all, the paper's behaviour)

    def schedule(self) -> list[float]:
        return threshold_schedule(self.initial_threshold, self.threshold_step, self.max_attempts)


@dataclass
class StreamResult:
    record: StreamRecord
    frames: np.ndarray | None = None  # erased video (T, H, W, 3) or background image (1, H, W, 3)
    masks: np.ndarray | None = None  # boolean (T, H, W), dilated


@dataclass
class EpisodeResult:
    report: EpisodeReport
    erased: dict[str, np.ndarray] = field(default_factory=dict)  # camera -> (T, H, W, 3)
    masks: dict[str, np.ndarray] = field(default_factory=dict)  # camera -> bool (T, H, W)
    background: dict[str, np.ndarray] = field(default_factory=dict)  # camera -> (H, W, 3)


class CounterfactualSynthesizer:
    """Runs the stages for one episode; every stage is an injected component (see ``components``)."""

    def __init__(
        self,
        parser: TargetParser,
        detector: Detector,
        tracker: Tracker,
        inpainter: Inpainter,
        verifier: Verifier,
        settings: PipelineSettings | None = None,
        cache: InstructionCache | None = None,
        background_inpainter: Inpainter | None = None,
    ):
        self.parser, self.detector, self.tracker = parser, detector, tracker
        self.inpainter, self.verifier = inpainter, verifier
        self.background_inpainter = background_inpainter or inpainter
        self.settings = settings or PipelineSettings()
        self.cache = cache or InstructionCache(None)
        self.timings: dict[str, float] = {}
        self.frame_counts: dict[str, int] = {}

    # -- timing ---------------------------------------------------------------------------------
    def _timed(self, stage: str, frames: int, fn: Callable, *args):
        t0 = time.perf_counter()
        try:
            return fn(*args)
        finally:
            self.timings[stage] = self.timings.get(stage, 0.0) + time.perf_counter() - t0
            self.frame_counts[stage] = self.frame_counts.get(stage, 0) + frames

    def stage_fps(self) -> dict[str, float]:
        """Frames per second of each stage over everything this synthesizer ran."""
        return {k: self.frame_counts[k] / v for k, v in self.timings.items() if v > 0}

    # -- stages ---------------------------------------------------------------------------------
    def target_description(self, instruction: str, frames: np.ndarray) -> tuple[str, bool]:
        cached = self.cache.get(instruction)
        if cached:
            return cached, True
        picks = [frames[i] for i in second_half_indices(len(frames), self.settings.parse_frames)]
        description = self._timed("parse", len(picks), self.parser.describe_target, instruction, picks)
        if description:  # only successful parses are cached (the paper's rule)
            self.cache.put(instruction, description)
        return description, False

    def _attempts(
        self,
        camera: str,
        stream: str,
        frames: np.ndarray,
        phrases: list[str],
        max_area: float,
        inpainter: Inpainter,
        verify: Callable[[np.ndarray], Verdict],
    ) -> StreamResult:
        record = StreamRecord(camera=camera, stream=stream, prompts=list(phrases))
        t, h, w = frames.shape[:3]
        fixed = self.settings.prompt_frame
        candidates = sample_indices(t, self.settings.prompt_candidates) if fixed < 0 else [min(fixed, t - 1)]
        for i, threshold in enumerate(self.settings.schedule()):
            att = AttemptRecord(attempt=i + 1, threshold=threshold, prompt=" . ".join(phrases))
            record.attempts.append(att)
            prompt_frame, det = self._detect_best(frames, candidates, phrases, threshold)
            att.prompt_frame = prompt_frame
            att.num_boxes = len(det)
            att.box_area_fraction = round(box_area_fraction(det.boxes, h, w), 6)
            if len(det) == 0:
                att.outcome = "no_detection"
                record.failure = f"nothing detected at threshold {threshold} (higher thresholds find less)"
                return StreamResult(record)
            if att.box_area_fraction > max_area:
                att.outcome = "area_rejected"
                continue
            if self.settings.max_boxes and len(det) > self.settings.max_boxes:
                top = np.argsort(-det.scores, kind="stable")[: self.settings.max_boxes]
                det = Detections(det.boxes[top], det.scores[top], [det.labels[i] for i in top])
            raw = self._timed("track", t, self.tracker.track, frames, det.boxes, prompt_frame)
            masks = mask_ops.dilate(raw, self.settings.dilation_kernel)
            att.mask_area_fraction = round(mask_ops.area_fraction(masks), 6)
            out = self._timed("inpaint", t, inpainter.inpaint, frames, masks)
            verdict = self._check(verify, out)
            att.verdict = asdict(verdict)
            if verdict.passed:
                att.outcome = "accepted"
                record.ok = True
                return StreamResult(record, frames=out, masks=masks)
            att.outcome = "verification_failed"
        last = record.attempts[-1].outcome if record.attempts else "no attempts"
        record.failure = f"all {len(record.attempts)} attempts failed (last: {last})"
        return StreamResult(record)

    @property
    def verifies(self) -> bool:
        return getattr(self.verifier, "enabled", True)

    def _check(self, verify: Callable[[np.ndarray], Verdict], out: np.ndarray) -> Verdict:
        return self._timed("verify", 1, verify, out) if self.verifies else verify(out)

    def _detect_best(self, frames, candidates, phrases, threshold):
        """Detections on each candidate frame; the frame whose best box scores highest prompts the
        tracker (ties: the earliest). One candidate is the paper's single prompt frame."""
        best_frame, best, best_score = candidates[0], None, -1.0
        for f in candidates:
            det = self._timed("detect", 1, self.detector.detect, frames[f], phrases, threshold)
            score = float(det.scores.max()) if len(det) else -1.0
            if best is None or score > best_score:
                best_frame, best, best_score = f, det, score
        return best_frame, best

    def erase(self, camera: str, frames: np.ndarray, target: str) -> StreamResult:
        return self._attempts(
            camera,
            "erased",
            frames,
            [target],
            self.settings.max_area_fraction,
            self.inpainter,
            lambda out: self.verifier.verify_erased(list(out), target),
        )

    def erase_with_masks(self, camera: str, frames: np.ndarray, masks: np.ndarray, target: str) -> StreamResult:
        """The erased stream from given target masks (``--masks=dataset``): one attempt, no detection."""
        record = StreamRecord(camera=camera, stream="erased", prompts=[target] if target else [], mask_source="dataset")
        att = AttemptRecord(attempt=1, threshold=None, prompt="")
        record.attempts.append(att)
        masks = mask_ops.dilate(masks, self.settings.dilation_kernel)
        att.mask_area_fraction = round(mask_ops.area_fraction(masks), 6)
        out = self._timed("inpaint", len(frames), self.inpainter.inpaint, frames, masks)
        verdict = self._check(lambda o: self.verifier.verify_erased(list(o), target), out)
        att.verdict = asdict(verdict)
        if verdict.passed:
            att.outcome, record.ok = "accepted", True
            return StreamResult(record, frames=out, masks=masks)
        att.outcome = "verification_failed"
        record.failure = "the verifier rejected the frames inpainted from the dataset's masks (not retried: same masks)"
        return StreamResult(record)

    def background(self, camera: str, frame0: np.ndarray) -> StreamResult:
        objects = with_robot(self._timed("parse", 1, self.parser.list_foreground, frame0))
        return self._attempts(
            camera,
            "background",
            frame0[None],
            objects,
            self.settings.background_max_area_fraction,
            self.background_inpainter,
            lambda out: self.verifier.verify_background(out[0], objects),
        )

    # -- episode --------------------------------------------------------------------------------
    def run_episode(
        self,
        episode_index: int,
        task: str,
        frames_by_camera: dict[str, np.ndarray],
        streams: tuple[str, ...] = ("erased", "background"),
        target_masks: dict[str, np.ndarray] | None = None,
    ) -> EpisodeResult:
        """Every requested stream of every camera must succeed, else the episode is dropped.

        ``target_masks`` (camera -> boolean (T, H, W), undilated) replace detection and tracking for the
        erased stream; the target is then parsed only when the verifier needs its description."""
        cams = list(frames_by_camera)
        num_frames = len(frames_by_camera[cams[0]])
        report = EpisodeReport(episode_index=episode_index, num_frames=num_frames, task=task)
        result = EpisodeResult(report)
        t0 = time.perf_counter()
        if "erased" in streams and (target_masks is None or self.verifies):
            target, from_cache = self.target_description(task, frames_by_camera[cams[0]])
            report.target_description, report.description_from_cache = target, from_cache
            if not target:
                report.drop_reason = "target parsing returned no usable description"
                return result
        for cam in cams:
            frames = frames_by_camera[cam]
            if "erased" in streams:
                res = (
                    self.erase(cam, frames, report.target_description)
                    if target_masks is None
                    else self.erase_with_masks(cam, frames, target_masks[cam], report.target_description)
                )
                report.streams.append(res.record)
                if not res.record.ok:
                    report.drop_reason = f"{cam} erased: {res.record.failure}"
                    break
                result.erased[cam], result.masks[cam] = res.frames, res.masks
            if "background" in streams:
                res = self.background(cam, frames[0])
                report.streams.append(res.record)
                if not res.record.ok:
                    report.drop_reason = f"{cam} background: {res.record.failure}"
                    break
                result.background[cam] = res.frames[0]
        report.kept = not report.drop_reason
        report.seconds["total"] = round(time.perf_counter() - t0, 3)
        if not report.kept:
            result.erased, result.masks, result.background = {}, {}, {}
        return result
