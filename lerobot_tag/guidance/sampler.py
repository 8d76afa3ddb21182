"""The guided Euler loop, written once for every flow-matching policy.

Both branches run as one batch of 2B: the cond half sees the real image embeddings, the uncond
half the same ones with the guided cameras replaced. One prefix forward fills one KV cache for the
2B batch, and each Euler step is one expert call at 2B whose two halves are combined by the TAG
rule. RTC wraps the guided velocity through LeRobot's own ``euler_integrate``.

With a guidance interval only the steps inside it are guided; the others take the plain cond
velocity from the cond half of the same prefix cache, so the uncond branch costs nothing there.

The model module (``PI0Pytorch``, ``PI05Pytorch``, ``VLAFlowMatching`` subclasses) mixes in
:class:`GuidedSamplerMixin` and provides the model hooks of :class:`~.adapter.TAGModelAdapter`: how
images become embeddings, how the prefix KV cache is built from embeddings, one denoise step on that
cache (which also owns the cache reuse rule: pi0/pi05 clone it per step, smolvla crops it back), and
the cond half of a prefix. The loop calls nothing else of the model but the base members listed in
:data:`~.adapter.MODEL_BASE_MEMBERS`.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor

from lerobot.policies.common.flow_matching import euler_integrate

from .adapter import TAGModelAdapter
from .guiders import guider_for
from .rule import residual_norm


def doubled(x: Tensor) -> Tensor:
    """``[x; x]`` along the batch: the same input for the cond and the uncond half."""
    return torch.cat([x, x], dim=0)


def first_rows(x: Any, n: int) -> Any:
    """The first ``n`` batch rows of a tensor, a dict of them, or a transformers ``DynamicCache``."""
    if x is None:
        return None
    if torch.is_tensor(x):
        return x[:n]
    if isinstance(x, dict):
        return {k: first_rows(v, n) for k, v in x.items()}
    from transformers import DynamicCache

    if isinstance(x, DynamicCache):
        return DynamicCache(tuple((k[:n], v[:n], window) for k, v, window in x))
    raise TypeError(f"cannot take batch rows of a {type(x).__name__}")


class GuidedSamplerMixin(TAGModelAdapter):
    """``sample_actions_guided`` over the model hooks of :class:`~.adapter.TAGModelAdapter`; mixed into a LeRobot
    flow-matching model module (before it), whose ``sample_noise``, ``rtc_processor`` and ``_rtc_enabled`` it calls."""

    last_guidance_residual_norms: Tensor | None = None

    # --- the loop -------------------------------------------------------------------------------
    @torch.no_grad()
    def sample_actions_guided(
        self,
        cond_img_embs: list[Tensor],
        uncond_img_embs: list[Tensor],
        img_masks: list[Tensor],
        inputs: dict[str, Tensor],
        guidance_scale: float,
        noise: Tensor | None = None,
        num_steps: int | None = None,
        **kwargs,
    ) -> Tensor:
        """Euler integration of ``v_u + w (v_c - v_u)``. Embeddings of batch 1 (a static uncond
        image shared by the batch) are expanded; ``inputs`` are per-sample prefix inputs (tokens,
        masks, state) that both branches share."""
        num_steps = num_steps or self.tag_num_steps()
        bsize = img_masks[0].shape[0]
        if noise is None:
            device = img_masks[0].device
            noise = self.sample_noise((bsize, self.config.chunk_size, self.config.max_action_dim), device)
        img_embs = [
            torch.cat([c.expand(bsize, -1, -1), u.expand(bsize, -1, -1)], dim=0)
            for c, u in zip(cond_img_embs, uncond_img_embs, strict=True)
        ]
        prefix = self.tag_prefix_cache(
            img_embs, [doubled(m) for m in img_masks], {k: doubled(v) for k, v in inputs.items()}
        )
        guided_steps = self.config.guided_steps(num_steps)
        cond_prefix = None if all(guided_steps) else self.tag_cond_prefix(prefix, bsize)
        guider = guider_for(self, self.config.guider)  # reset per chunk: no state crosses chunks (see .guiders)
        norms: list[Tensor] = []

        def guided_velocity(x_t: Tensor, timestep: Tensor) -> Tensor:
            # euler_integrate (and RTC inside it) evaluates the velocity once per step, in order.
            step = len(norms)
            if not guided_steps[step]:
                norms.append(torch.full((bsize,), float("nan"), device=x_t.device))  # not guided: no residual
                return self.tag_denoise(cond_prefix, x_t, timestep)
            v = self.tag_denoise(prefix, doubled(x_t), doubled(timestep))
            v_cond, v_uncond = v[:bsize], v[bsize:]
            norms.append(residual_norm(v_cond, v_uncond))
            return guider(v_cond, v_uncond, guidance_scale, step, num_steps, timestep)

        actions = euler_integrate(
            guided_velocity,
            noise,
            num_steps,
            rtc_processor=self.rtc_processor,
            rtc_enabled=self._rtc_enabled(),
            inference_delay=kwargs.get("inference_delay"),
            prev_chunk_left_over=kwargs.get("prev_chunk_left_over"),
            execution_horizon=kwargs.get("execution_horizon"),
        )
        self.last_guidance_residual_norms = torch.stack(norms)
        return actions
