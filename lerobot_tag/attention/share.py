"""How much of the action tokens' attention on a camera falls on an object: the attention share.

``share = sum of attention on the patches an object covers / sum of attention on all the camera's
patches``, so it is 1 when the action tokens look at that camera only where the object is, and the
object's fraction of patches (the ``chance`` level) when they look at the camera uniformly. It is
normalized over the camera's patches only, so it does not depend on how much attention the camera
gets against the other keys (wrist, language, the suffix).

A patch counts as covered when more than ``min_fraction`` of its pixels belong to the object. The
default 0 (any pixel) is the rule for objects smaller than a patch: a tag_clutter block is about 25
of a 64 px image's pixels against 256 per 16 px patch, so a majority rule would cover nothing.
"""

from __future__ import annotations

import torch
from torch import Tensor


def patch_fractions(mask: Tensor, grid: tuple[int, int]) -> Tensor:
    """(..., H, W) bool -> (..., rows * cols): the fraction of each patch's pixels in the mask, row-major."""
    rows, cols = grid
    *lead, h, w = mask.shape
    if h % rows or w % cols:
        raise ValueError(f"a {h}x{w} mask does not split into a {rows}x{cols} patch grid")
    m = mask.float().reshape(*lead, rows, h // rows, cols, w // cols)
    return m.mean(dim=(-3, -1)).reshape(*lead, rows * cols)


def covered_patches(mask: Tensor, grid: tuple[int, int], min_fraction: float = 0.0) -> Tensor:
    """(..., H, W) bool -> (..., patches) bool: patches with more than ``min_fraction`` of their pixels in the mask."""
    if not 0.0 <= min_fraction < 1.0:
        raise ValueError(f"min_fraction={min_fraction} must be in [0, 1)")
    return patch_fractions(mask, grid) > min_fraction


def attention_share(patch_attention: Tensor, covered: Tensor) -> Tensor:
    """(..., patches) attention and (patches,) bool -> (...): the covered patches' part of the attention."""
    covered = covered.to(patch_attention.dtype)
    total = patch_attention.sum(dim=-1)
    return (patch_attention * covered).sum(dim=-1) / total.clamp_min(torch.finfo(total.dtype).tiny)


def chance(covered: Tensor) -> float:
    """The share under uniform attention over the camera's patches."""
    return float(covered.float().mean())


def object_shares(patch_attention: Tensor, target: Tensor, distractors: list[Tensor]) -> dict:
    """The target's share, each distractor's and the most attended distractor's, for one map (patches,).

    A distractor that covers no patch (hidden behind the arm) has share 0 and cannot be the most attended.
    """
    target_share = float(attention_share(patch_attention, target))
    d_shares = [float(attention_share(patch_attention, d)) for d in distractors]
    top = max(range(len(d_shares)), key=d_shares.__getitem__) if d_shares else None
    return {
        "target": target_share,
        "distractors": d_shares,
        "top_distractor": None if top is None else d_shares[top],
        "top_distractor_index": top,
        "target_above_distractors": top is None or target_share > d_shares[top],
    }
