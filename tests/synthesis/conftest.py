"""Shared fixtures: tiny random models of the real transformers classes (built offline once per
session) and small synthetic LeRobotDatasets with exact counterfactual streams."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")

from lerobot_tag.synthesis import tiny_models
from lerobot_tag.synthesis.components import Detections
from lerobot_tag.synthesis.report import Verdict


@pytest.fixture(scope="session")
def tiny_dirs(tmp_path_factory):
    root = tmp_path_factory.mktemp("tiny_models")
    return {
        "detector": str(tiny_models.build_tiny_grounding_dino(root / "grounding_dino")),
        "tracker": str(tiny_models.build_tiny_sam2_video(root / "sam2_video")),
        "vlm": str(tiny_models.build_tiny_qwen3_vl(root / "qwen3_vl")),
    }


@pytest.fixture(scope="session")
def toy_source(tmp_path_factory):
    """3 episodes x 6 frames, 48x64 images, no counterfactual streams (input for the CLI)."""
    from lerobot_tag.synthesis.toy_dataset import write_toy_dataset

    root = tmp_path_factory.mktemp("toy") / "source"
    write_toy_dataset(root, repo_id="local/toy_source", with_ground_truth=False)
    return root


# -- scripted components for the schedule / retry logic -----------------------------------------------
class ScriptedParser:
    def __init__(self, description="red block", objects=("green block",)):
        self.description, self.objects = description, list(objects)
        self.calls = 0

    def describe_target(self, instruction, frames):
        self.calls += 1
        return self.description

    def list_foreground(self, frame):
        return list(self.objects)


class ThresholdDetector:
    """Returns ``boxes_by_threshold[threshold]`` (controlled detections) and records the calls."""

    def __init__(self, boxes_by_threshold: dict[float, list[list[float]]], default=None):
        self.table = {round(k, 4): v for k, v in boxes_by_threshold.items()}
        self.default = default
        self.calls: list[tuple[list[str], float]] = []

    def detect(self, image, phrases, threshold):
        self.calls.append((list(phrases), threshold))
        boxes = self.table.get(round(threshold, 4), self.default) or []
        b = np.asarray(boxes, np.float32).reshape(-1, 4)
        return Detections(boxes=b, scores=np.full(len(b), threshold + 0.01, np.float32), labels=[phrases[0]] * len(b))


class BoxTracker:
    """Masks are the boxes themselves on every frame (exact, so dilation is observable)."""

    def track(self, frames, boxes, prompt_frame=0):
        from lerobot_tag.synthesis.masks import boxes_to_masks

        t, h, w = frames.shape[:3]
        m = boxes_to_masks(boxes, h, w).any(axis=0) if len(boxes) else np.zeros((h, w), bool)
        return np.repeat(m[None], t, axis=0)


class ScriptedVerifier:
    """Fails the first ``failures`` checks, then passes."""

    def __init__(self, failures=0):
        self.failures = failures
        self.calls = 0

    def _next(self):
        self.calls += 1
        if self.calls <= self.failures:
            return Verdict(
                passed=False,
                target_visible=True,
                scene_damaged=False,
                raw="yes no",
                reason="target still visible",
            )
        return Verdict(passed=True, target_visible=False, scene_damaged=False, raw="no no")

    def verify_erased(self, frames, target):
        return self._next()

    def verify_background(self, image, objects):
        return self._next()


@pytest.fixture
def scripted():
    """The scripted components above, as a namespace (tests build them with their own settings)."""
    import types

    return types.SimpleNamespace(
        Parser=ScriptedParser, Detector=ThresholdDetector, Tracker=BoxTracker, Verifier=ScriptedVerifier
    )
