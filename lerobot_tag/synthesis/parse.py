"""Stage 1: target parsing. The VLM turns an instruction plus late frames into a generic visual
description that an open-vocabulary detector can find; a JSON cache parses each instruction once."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from .report import write_json_atomic

TARGET_PROMPT = (
    'A robot performs the task: "{instruction}". These frames come from the second half of the '
    "demonstration. Name the single object the robot manipulates, as a short visual description an "
    "object detector can find: 1 to 4 generic words for colour, shape and category (for example "
    '"red diamond card" for "poker 3 of diamonds", "blue cup"). Ignore fine textures, printed text and '
    "numbers. Answer with the description only."
)

FOREGROUND_PROMPT = (
    "List every movable object, item and obstacle in this image (not the table, walls or floor), "
    "one per line, each as a short visual description of 1 to 4 generic words for colour, shape and "
    "category. Ignore fine textures, printed text and numbers. Answer with the list only."
)

ROBOT_PHRASE = "robot arm"
MAX_WORDS = 6


def second_half_indices(num_frames: int, count: int) -> list[int]:
    """``count`` evenly spaced frame indices from the latter half of an episode.

    The paper samples only there: early frames show the scene before the arm engages the target,
    which misleads the VLM about which object matters.
    """
    if num_frames < 1:
        raise ValueError("episode has no frames")
    start = num_frames // 2
    idx = np.linspace(start, num_frames - 1, num=max(1, min(count, num_frames - start)))
    return sorted({round(float(i)) for i in idx})


def clean_phrase(text: str) -> str:
    """First line of a VLM answer reduced to a detector phrase: lower case, letters/digits/spaces,
    at most ``MAX_WORDS`` words; '' when nothing usable is left."""
    line = next((ln for ln in text.strip().splitlines() if ln.strip()), "")
    line = re.sub(r"^\s*(?:[-*\u2022]|\d+[.)])\s*", "", line)  # list bullets / numbering
    line = re.sub(r"(?i)^(the target( object)? is|target:|answer:)\s*", "", line)
    line = re.sub(r"[^a-z0-9 \-]", " ", line.lower())
    words = [w for w in line.split() if w not in {"a", "an", "the"}]
    return " ".join(words[:MAX_WORDS])


def parse_object_list(text: str, max_objects: int = 10) -> list[str]:
    """A list answer (lines or commas) -> unique cleaned phrases."""
    parts = re.split(r"[\n,;]+", text)
    out: list[str] = []
    for p in parts:
        c = clean_phrase(p)
        if c and c not in out:
            out.append(c)
    return out[:max_objects]


def with_robot(objects: list[str]) -> list[str]:
    """The paper mandates the robot arm in the background variant's list."""
    has_robot = any("robot" in o or o in {"arm", "gripper"} for o in objects)
    return objects if has_robot else [*objects, ROBOT_PHRASE]


class InstructionCache:
    """JSON key-value store ``{instruction: description}``; identical instructions share a target.

    Keys are normalised (whitespace collapsed, case folded). The file is rewritten atomically on every
    new entry, so a killed run never leaves it half-written. Users may edit it by hand to correct a
    description; edited entries are used as-is.
    """

    def __init__(self, path: str | Path | None):
        self.path = Path(path) if path else None
        self.entries: dict[str, str] = {}
        if self.path and self.path.exists():
            try:
                data = json.loads(self.path.read_text())
            except json.JSONDecodeError as e:
                raise ValueError(f"instruction cache {self.path} is not valid JSON ({e}); fix or delete it.") from e
            if not isinstance(data, dict) or not all(isinstance(v, str) for v in data.values()):
                raise ValueError(f"instruction cache {self.path} must be a JSON object of strings.")
            self.entries = {self.key(k): v for k, v in data.items()}

    @staticmethod
    def key(instruction: str) -> str:
        return " ".join(instruction.split()).casefold()

    def get(self, instruction: str) -> str | None:
        return self.entries.get(self.key(instruction))

    def put(self, instruction: str, description: str) -> None:
        self.entries[self.key(instruction)] = description
        if self.path:
            write_json_atomic(self.path, self.entries)


class VLMTargetParser:
    def __init__(self, vlm, max_objects: int = 10):
        self.vlm = vlm
        self.max_objects = max_objects

    def describe_target(self, instruction: str, frames: list[np.ndarray]) -> str:
        return clean_phrase(self.vlm.ask(frames, TARGET_PROMPT.format(instruction=instruction)))

    def list_foreground(self, frame: np.ndarray) -> list[str]:
        return parse_object_list(self.vlm.ask([frame], FOREGROUND_PROMPT, max_new_tokens=96), self.max_objects)
