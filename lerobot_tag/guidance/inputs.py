"""Checks on what a TAG policy reads from a batch, so that bad input fails by name, not as NaN actions.

A NaN in one pixel of a ``_background`` stream goes through the vision tower into every guided
chunk of the episode (and a NaN target mask compares as "not target"): the actions come out NaN or
silently wrong, far from the cause. One ``isfinite`` per image costs microseconds.
"""

from __future__ import annotations

import torch
from torch import Tensor

from .. import naming


def check_finite(batch: dict[str, Tensor], keys) -> None:
    """A ValueError naming the first of ``keys`` in ``batch`` that holds NaN or Inf."""
    for key in keys:
        value = batch.get(key)
        if not torch.is_tensor(value) or not value.is_floating_point():
            continue
        finite = torch.isfinite(value)
        if not finite.all():
            bad = int((~finite).sum())
            raise ValueError(
                f"{key} holds {bad} NaN or Inf values (of {value.numel()}): the policy would return NaN or "
                "wrong actions. Fix where this image comes from (a failed render, decode or inpainting; a "
                "background file with an alpha channel of NaNs) before it reaches the policy."
            )


def image_keys(batch: dict[str, Tensor], cameras) -> list[str]:
    """The model cameras and every counterfactual stream present in ``batch``."""
    return [k for k in cameras if k in batch] + [k for k in batch if naming.is_counterfactual_key(k)]
