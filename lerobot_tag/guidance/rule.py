"""The TAG guidance rule, kept apart from the model so that schedules can be added and tested alone."""

from __future__ import annotations

from torch import Tensor


def tag_velocity(v_cond: Tensor, v_uncond: Tensor, guidance_scale: float) -> Tensor:
    """``v_uncond + w (v_cond - v_uncond)`` (the paper's Eq. 2, applied at every Euler step)."""
    return v_uncond + guidance_scale * (v_cond - v_uncond)


def residual_norm(v_cond: Tensor, v_uncond: Tensor) -> Tensor:
    """Per-sample L2 norm of the guidance residual ``v_cond - v_uncond`` over the whole chunk."""
    return (v_cond - v_uncond).detach().flatten(1).norm(dim=1)
