"""What the policy being trained says about the swap, for a swap step loaded from any checkpoint.

``lerobot-train`` runs the preprocessor saved with the checkpoint it starts from (resume, fine-tuning),
so a loaded swap step holds the probability, cameras and dataset of *that* run. LeRobot's
``make_policy`` builds the policy from the current run's config and dataset (``_runtime_dataset_meta``);
the TAG policies register them here, and the swap step prefers them to its saved fields. Custom loops
that build no policy through ``make_policy`` use the step's own fields.

Why a process-wide context, not an argument: LeRobot 0.6.1 has no other path. ``lerobot-train`` makes the
preprocessor with ``make_pre_post_processors(cfg.policy, pretrained_path, **processor_kwargs)``
(scripts/lerobot_train.py, 349-399): a new pipeline's factory gets ``dataset_meta`` only for reward models,
and a saved pipeline gets only overrides keyed by LeRobot's own step names (device, normalizer, rename,
relative actions), so neither can reach a plugin's step. The policy is the one object built from this
run's config and dataset (``make_policy(cfg.policy, ds_meta=dataset.meta)``, the config carrying
``_runtime_dataset_meta``), so it hands them over here. ``counterfactual_prob`` therefore has two copies:
the config's (this run) and the step's saved field (the run that wrote the checkpoint); this context says
which one holds.

The swap runs in the training process after the dataloader (``batch = preprocessor(batch)``), so
frames it reads from the frame store miss the dataset's image transforms, which LeRobot's reader
applies to every camera inside the dataloader workers. The context therefore also carries the
dataset's own transforms (:func:`dataset_image_transforms`), which the swap applies to those frames.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class TrainingContext:
    dataset_root: Path
    counterfactual_prob: float
    guided_cameras: tuple[str, ...]
    repo_id: str | None = None  # names the dataset in the fix for a store a hub download left out
    image_transforms: Callable | None = None  # the dataset's own (LeRobot's ImageTransforms), or None


_current: TrainingContext | None = None


def register(context: TrainingContext | None) -> None:
    global _current
    _current = context


def current() -> TrainingContext | None:
    return _current


def dataset_image_transforms(dataset_meta: Any) -> Callable | None:
    """The image transforms of the dataset whose metadata LeRobot's ``make_policy`` was given.

    ``make_policy`` receives only ``dataset.meta``; the transforms live on the dataset object, which
    ``lerobot-train``'s ``train()`` holds in a local variable while it builds the policy, and LeRobot 0.6.1
    passes the dataset to nothing the plugin runs (no factory argument, no processor override). The calling
    frames are searched for a torch dataset whose ``meta`` *is* that metadata (the eval split may share
    it, with no transforms, hence the first one that has transforms). None when there is none, e.g. a
    custom loop: set ``CounterfactualSwapProcessorStep.image_transforms`` there.
    """
    from torch.utils.data import Dataset

    frame = inspect.currentframe()
    try:
        while frame is not None:
            for value in list(frame.f_locals.values()):
                if (
                    isinstance(value, Dataset)
                    and getattr(value, "meta", None) is dataset_meta
                    and getattr(value, "image_transforms", None) is not None
                ):
                    return value.image_transforms
            frame = frame.f_back
    finally:
        del frame
    return None
