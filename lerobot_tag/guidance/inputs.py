"""Checks on what a TAG policy reads from a batch, so that bad input fails by name, not as NaN actions.

A NaN in one pixel of a ``_background`` stream goes through the vision tower into every guided
chunk of the episode (and a NaN target mask compares as "not target"); a NaN state becomes NaN
actions (pi0, SmolVLA) or, written into pi05's prompt as a state bin, finite and wrong ones: the
actions come out NaN or silently wrong, far from the cause. One ``isfinite`` per tensor costs
microseconds. A camera tensor of the wrong layout fails here by name instead of deep in a conv.
"""

from __future__ import annotations

import logging

import torch
from torch import Tensor

from lerobot.utils.constants import OBS_STATE

from .. import naming

logger = logging.getLogger(__name__)


def check_finite(batch: dict[str, Tensor], keys) -> None:
    """A ValueError naming the first of ``keys`` in ``batch`` that holds NaN or Inf."""
    for key in keys:
        value = batch.get(key)
        if not torch.is_tensor(value) or not value.is_floating_point():
            continue
        finite = torch.isfinite(value)
        if not finite.all():
            bad = int((~finite).sum())
            what = (
                "this state comes from (a sensor dropout, a failed read, a division by zero in a conversion)"
                if key == OBS_STATE
                else "this image comes from (a failed render, decode or inpainting; a background file with an "
                "alpha channel of NaNs)"
            )
            raise ValueError(
                f"{key} holds {bad} NaN or Inf values (of {value.numel()}): the policy would return NaN or "
                f"wrong actions. Fix where {what} before it reaches the policy."
            )


def check_camera_layout(batch: dict[str, Tensor], cameras) -> None:
    """Each model camera must be (B, 3, H, W) (or (B, T, 3, H, W)), channels first, as LeRobot's cameras are."""
    for key in cameras:
        value = batch.get(key)
        if not torch.is_tensor(value):
            continue
        channels = value.shape[-3] if value.ndim in (4, 5) else None
        if channels == 3:
            continue
        hint = (
            "It looks channels-last (B, H, W, C): permute it to (B, C, H, W)."
            if value.ndim == 4 and value.shape[-1] in (1, 3, 4)
            else "Convert it to RGB (a grey image: repeat its channel; RGBA: drop alpha) as LeRobot's cameras give."
        )
        raise ValueError(
            f"{key} has shape {tuple(value.shape)}; a model camera must be (B, 3, H, W) float in [0, 1]. {hint}"
        )


def warn_if_resized(batch: dict[str, Tensor], features, warned: set[str]) -> None:
    """Warn once per camera when its frames are not the size the policy was trained on (LeRobot resizes them
    silently to the model's resolution, so a policy trained on 64 px frames then sees 96 px frames rescaled)."""
    for key, feature in features.items():
        value = batch.get(key)
        if not torch.is_tensor(value) or key in warned or len(feature.shape) != 3:
            continue
        trained, got = tuple(feature.shape[-2:]), tuple(value.shape[-2:])
        if trained != got:
            warned.add(key)
            logger.warning(
                "%s is %dx%d, but this policy was trained on %dx%d frames (its config's input_features): the "
                "frames are resized, which a policy trained at one size has not seen. Give it frames of the "
                "trained size (tag_clutter: --env.image_size=%d; tag_libero: --env.observation_height/width).",
                key,
                got[0],
                got[1],
                trained[0],
                trained[1],
                trained[0],
            )


def image_keys(batch: dict[str, Tensor], cameras) -> list[str]:
    """The model cameras and every counterfactual stream present in ``batch``."""
    return [k for k in cameras if k in batch] + [k for k in batch if naming.is_counterfactual_key(k)]
