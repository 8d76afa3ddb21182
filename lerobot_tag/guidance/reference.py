"""The naive two-pass TAG: two prefixes (two KV caches) and two expert calls per Euler step.

This is what RLinf's CFG for openpi pi0 does. It is the correctness reference of the batched
sampler and the ~2x baseline of ``benchmarks/guidance_overhead.py``; it is not used at inference.
Each policy's ``reference.py`` builds the prefixes and the denoise call from its LeRobot base
policy's own methods; the Euler loop here is written independently of ``sampler.py``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch
from torch import Tensor


@torch.no_grad()
def two_pass_euler(
    denoise: Callable[[Any, Tensor, Tensor], Tensor],
    cond_prefix: Any,
    uncond_prefix: Any,
    noise: Tensor,
    num_steps: int,
    guidance_scale: float,
    guidance_interval: tuple[float, float] | None = None,
) -> tuple[Tensor, Tensor]:
    """``(x_0, residual_norms)``: Euler from t = 1 to 0 of ``v_u + w (v_c - v_u)``, norms (num_steps, B).

    With ``guidance_interval`` ``(t_lo, t_hi)``, steps whose start time is outside ``(t_lo, t_hi]`` take
    ``v_c`` alone (their norm is NaN)."""
    dt = -1.0 / num_steps
    x, norms = noise, []
    for step in range(num_steps):
        t = torch.full((noise.shape[0],), 1.0 + step * dt, device=noise.device)
        v_c = denoise(cond_prefix, x, t)
        start = (num_steps - step) / num_steps
        if guidance_interval is not None and not guidance_interval[0] < start <= guidance_interval[1]:
            norms.append(torch.full((noise.shape[0],), float("nan")))
            x = x + dt * v_c
            continue
        v_u = denoise(uncond_prefix, x, t)
        norms.append((v_c - v_u).flatten(1).norm(dim=1))
        x = x + dt * (v_u + guidance_scale * (v_c - v_u))
    return x, torch.stack(norms)
