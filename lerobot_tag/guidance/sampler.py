"""The guided Euler loop, written once for every flow-matching policy.

Both branches run as one batch of 2B: the cond half sees the real image embeddings, the uncond
half the same ones with the guided cameras replaced. One prefix forward fills one KV cache for the
2B batch, and each Euler step is one expert call at 2B whose two halves are combined by the TAG
rule. RTC wraps the guided velocity through LeRobot's own ``euler_integrate``.

With a guidance interval only the steps inside it are guided; the others take the plain cond
velocity from the cond half of the same prefix cache, so the uncond branch costs nothing there.

The model module (``PI0Pytorch``, ``PI05Pytorch``, ``VLAFlowMatching`` subclasses) mixes in
:class:`GuidedSamplerMixin` and provides the adapter: how images become embeddings, how the prefix
KV cache is built from embeddings, one denoise step on that cache (which also owns the cache reuse
rule: pi0/pi05 clone it per step, smolvla crops it back), and the cond half of a prefix.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor

from lerobot.policies.common.flow_matching import euler_integrate

from .rule import residual_norm, tag_velocity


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


class GuidedSamplerMixin:
    """``sample_actions_guided`` over an adapter; mixed into a LeRobot flow-matching model module."""

    last_guidance_residual_norms: Tensor | None = None

    # --- the adapter: what each policy supplies -----------------------------------------------
    def embed_images(self, images: list[Tensor]) -> list[Tensor]:
        """One embedding (B, tokens, width) per preprocessed camera image, as the prefix uses it."""
        raise NotImplementedError

    def tag_prefix_cache(self, img_embs: list[Tensor], img_masks: list[Tensor], inputs: dict[str, Tensor]) -> Any:
        """Run the prefix (images, language, and whatever else ``inputs`` holds) once; return what
        :meth:`tag_denoise` needs (pad masks, KV cache, ...)."""
        raise NotImplementedError

    def tag_denoise(self, prefix: Any, x_t: Tensor, timestep: Tensor) -> Tensor:
        """One velocity evaluation on the prefix of :meth:`tag_prefix_cache`; leaves the cache reusable."""
        raise NotImplementedError

    def tag_cond_prefix(self, prefix: Any, bsize: int) -> Any:
        """The cond half (first ``bsize`` rows) of a 2B prefix, for the steps outside the guidance interval."""
        raise NotImplementedError

    def tag_num_steps(self) -> int:
        return self.config.denoising_steps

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
        norms: list[Tensor] = []

        def guided_velocity(x_t: Tensor, timestep: Tensor) -> Tensor:
            # euler_integrate (and RTC inside it) evaluates the velocity once per step, in order.
            if not guided_steps[len(norms)]:
                norms.append(torch.full((bsize,), float("nan"), device=x_t.device))  # not guided: no residual
                return self.tag_denoise(cond_prefix, x_t, timestep)
            v = self.tag_denoise(prefix, doubled(x_t), doubled(timestep))
            v_cond, v_uncond = v[:bsize], v[bsize:]
            norms.append(residual_norm(v_cond, v_uncond))
            return tag_velocity(v_cond, v_uncond, guidance_scale)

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
