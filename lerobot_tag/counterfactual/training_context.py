"""What the policy being trained says about the swap, for a swap step loaded from any checkpoint.

``lerobot-train`` runs the preprocessor saved with the checkpoint it starts from (resume, fine-tuning),
so a loaded swap step holds the probability, cameras and dataset of *that* run. LeRobot's
``make_policy`` builds the policy from the current run's config and dataset (``_runtime_dataset_meta``);
``TAGPI0Policy`` registers them here, and the swap step prefers them to its saved fields. Custom loops
that build no policy through ``make_policy`` use the step's own fields.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class TrainingContext:
    dataset_root: Path
    counterfactual_prob: float
    guided_cameras: tuple[str, ...]
    repo_id: str | None = None  # names the dataset in the fix for a store a hub download left out


_current: TrainingContext | None = None


def register(context: TrainingContext | None) -> None:
    global _current
    _current = context


def current() -> TrainingContext | None:
    return _current
