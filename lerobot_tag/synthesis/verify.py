"""Stage 5: the VLM audits inpainted frames; a failed audit sends the episode back to detection."""

from __future__ import annotations

import json
import re

import numpy as np

from .report import Verdict

ERASED_PROMPT = (
    "These frames come from a robot video in which the {target} was digitally removed. Answer two "
    "questions. (a) target_visible: is any part of the {target} still visible? (b) scene_damaged: is the "
    "robot arm, the gripper or the table surface distorted, missing parts or showing unphysical "
    'artifacts? Reply with JSON only: {{"target_visible": "yes" or "no", "scene_damaged": "yes" or "no"}}'
)

BACKGROUND_PROMPT = (
    "This image should show an empty scene: the following were digitally removed: {objects}. Answer two "
    "questions. (a) target_visible: is any of them, or any other movable object or robot part, still "
    "visible? (b) scene_damaged: is the table surface or the static background distorted or showing "
    'unphysical artifacts? Reply with JSON only: {{"target_visible": "yes" or "no", "scene_damaged": "yes" or "no"}}'
)

_FIELDS = ("target_visible", "scene_damaged")


def _as_bool(value) -> bool | None:
    if isinstance(value, bool):
        return value
    if isinstance(value, str):
        v = value.strip().lower()
        if v in {"yes", "true", "y"}:
            return True
        if v in {"no", "false", "n"}:
            return False
    return None


def parse_verdict(text: str) -> Verdict:
    """Read the two answers from a JSON object, ``field: yes/no`` pairs, or two bare yes/no words.

    An answer that cannot be read fails: an unreadable audit must not let a bad episode through.
    """
    answers: dict[str, bool | None] = {}
    match = re.search(r"\{.*?\}", text, flags=re.DOTALL)
    if match:
        try:
            data = json.loads(match.group(0))
            answers = {k: _as_bool(data.get(k)) for k in _FIELDS}
        except (json.JSONDecodeError, AttributeError):
            answers = {}
    if not answers or None in answers.values():
        for k in _FIELDS:
            m = re.search(rf"{k}\W+(yes|no|true|false)", text, flags=re.IGNORECASE)
            if m:
                answers[k] = _as_bool(m.group(1))
    if any(answers.get(k) is None for k in _FIELDS):
        words = re.findall(r"\b(yes|no)\b", text, flags=re.IGNORECASE)
        if len(words) >= 2:
            answers = {k: _as_bool(w) for k, w in zip(_FIELDS, words[:2], strict=True)}
    visible, damaged = answers.get("target_visible"), answers.get("scene_damaged")
    if visible is None or damaged is None:
        return Verdict(
            passed=False,
            target_visible=visible,
            scene_damaged=damaged,
            raw=text,
            reason="unreadable verifier answer",
        )
    reasons = [r for r, bad in (("target still visible", visible), ("scene damaged", damaged)) if bad]
    return Verdict(
        passed=not reasons, target_visible=visible, scene_damaged=damaged, raw=text, reason="; ".join(reasons)
    )


def sample_indices(num_frames: int, count: int) -> list[int]:
    """``count`` evenly spaced frames over the whole episode (the audit looks at all of it)."""
    return sorted({round(float(i)) for i in np.linspace(0, num_frames - 1, num=max(1, min(count, num_frames)))})


class VLMVerifier:
    def __init__(self, vlm, num_frames: int = 4):
        self.vlm = vlm
        self.num_frames = num_frames

    def verify_erased(self, frames: list[np.ndarray], target: str) -> Verdict:
        picks = [frames[i] for i in sample_indices(len(frames), self.num_frames)]
        return parse_verdict(self.vlm.ask(picks, ERASED_PROMPT.format(target=target), max_new_tokens=40))

    def verify_background(self, image: np.ndarray, objects: list[str]) -> Verdict:
        prompt = BACKGROUND_PROMPT.format(objects=", ".join(objects))
        return parse_verdict(self.vlm.ask([image], prompt, max_new_tokens=40))


class AcceptAllVerifier:
    """``--verify.enabled=false``: every result passes (recorded as unverified in the report)."""

    enabled = False  # the pipeline leaves it out of the per-stage throughput

    def verify_erased(self, frames, target) -> Verdict:
        return Verdict(passed=True, reason="verification disabled")

    def verify_background(self, image, objects) -> Verdict:
        return Verdict(passed=True, reason="verification disabled")
