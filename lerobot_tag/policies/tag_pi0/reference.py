"""The naive two-pass TAG for pi0 and pi0's plain chunk, written only with LeRobot's own pi0 methods.

Two prefixes (two KV caches) and two expert calls per Euler step (see
:mod:`lerobot_tag.guidance.reference`): the correctness reference of the batched sampler and the
~2x baseline of ``benchmarks/guidance_overhead.py``; not used at inference.
"""

from __future__ import annotations

import torch
from torch import Tensor

from lerobot.policies.pi0.modeling_pi0 import PI0Policy, PI0Pytorch
from lerobot.utils.constants import ACTION

from ...guidance.reference import two_pass_euler
from ..common.paligemma_reference import paligemma_prefix, vision_tower  # noqa: F401  (vision_tower: re-exported for the tests)


@torch.no_grad()
def two_pass_tag(
    policy: PI0Policy, cond_batch: dict, uncond_batch: dict, guidance_scale: float, noise: Tensor
) -> tuple[Tensor, Tensor]:
    """``(actions, residual_norms)``: actions (B, chunk, action_dim), norms (num_steps, B)."""
    state = PI0Policy.prepare_state(policy, cond_batch)

    def denoise(pad_kv, x, t):
        return PI0Pytorch.denoise_step(policy.model, state, *pad_kv, x, t)

    cond, uncond = (paligemma_prefix(policy, PI0Policy, PI0Pytorch, b) for b in (cond_batch, uncond_batch))
    x, norms = two_pass_euler(
        denoise, cond, uncond, noise, policy.config.num_inference_steps, guidance_scale, policy.config.guidance_interval
    )
    return x[:, :, : policy.config.output_features[ACTION].shape[0]], norms


def plain_chunk(policy, batch: dict, noise: Tensor, **kwargs) -> Tensor:
    """LeRobot's own pi0 chunk, called on the TAG policy (same weights and noise): what w = 1 must equal."""
    return PI0Policy.predict_action_chunk(policy, batch, noise=noise, **kwargs)
