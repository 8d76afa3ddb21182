"""The five stage interfaces. Each stage is a small object with one job, so any of them can be
swapped (another detector, a learned inpainter, a scripted verifier in tests) without touching
the retry logic in ``pipeline.py``.

Images are uint8 RGB arrays (H, W, 3); videos are (T, H, W, 3); masks are boolean (T, H, W).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from .report import Verdict


@dataclass
class Detections:
    """Boxes in pixel xyxy on the prompt frame, with scores and the phrase each box matched."""

    boxes: np.ndarray = field(default_factory=lambda: np.zeros((0, 4), np.float32))
    scores: np.ndarray = field(default_factory=lambda: np.zeros((0,), np.float32))
    labels: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.boxes)


@runtime_checkable
class TargetParser(Protocol):
    def describe_target(self, instruction: str, frames: list[np.ndarray]) -> str:
        """A short generic visual description of the manipulated object (``"red cube"``)."""

    def list_foreground(self, frame: np.ndarray) -> list[str]:
        """Every movable object in the frame, as short visual descriptions (robot arm not required)."""


@runtime_checkable
class Detector(Protocol):
    def detect(self, image: np.ndarray, phrases: list[str], threshold: float) -> Detections:
        """All boxes whose confidence for any of ``phrases`` is at least ``threshold``."""


@runtime_checkable
class Tracker(Protocol):
    def track(self, frames: np.ndarray, boxes: np.ndarray, prompt_frame: int = 0) -> np.ndarray:
        """Boolean masks (T, H, W): every box tracked as its own object, then merged by union."""


@runtime_checkable
class Inpainter(Protocol):
    name: str

    def inpaint(self, frames: np.ndarray, masks: np.ndarray) -> np.ndarray:
        """Frames (T, H, W, 3) uint8 with the masked pixels replaced by plausible background."""


@runtime_checkable
class Verifier(Protocol):
    def verify_erased(self, frames: list[np.ndarray], target: str) -> Verdict:
        """Fails when the target is still visible or the robot, gripper or table is destroyed."""

    def verify_background(self, image: np.ndarray, objects: list[str]) -> Verdict:
        """Fails when any of ``objects`` (robot included) is still visible or the scene is destroyed."""


class NotLoaded:
    """Stands in for a stage this run's settings never call (``--masks=dataset --streams=erased`` needs no
    detector or tracker; without verification, no VLM either), so its weights are never loaded."""

    def __init__(self, stage: str):
        self.stage = stage

    def _fail(self, *args, **kwargs):
        raise RuntimeError(f"the {self.stage} stage was called although this run's settings left it unloaded")

    describe_target = list_foreground = detect = track = _fail
