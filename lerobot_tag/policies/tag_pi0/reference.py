"""The naive two-pass TAG for pi0, written only with LeRobot's own pi0 methods.

Two prefixes (two KV caches) and two expert calls per Euler step (see
:mod:`lerobot_tag.guidance.reference`): the correctness reference of the batched sampler and the
~2x baseline of ``benchmarks/guidance_overhead.py``; not used at inference.
"""

from __future__ import annotations

import torch
from torch import Tensor

from lerobot.policies.common.vla_utils import make_att_2d_masks, prepare_attention_masks_4d
from lerobot.policies.pi0.modeling_pi0 import PI0Policy, PI0Pytorch
from lerobot.utils.constants import ACTION, OBS_LANGUAGE_ATTENTION_MASK, OBS_LANGUAGE_TOKENS

from ...guidance.reference import two_pass_euler


def paligemma_prefix(policy, policy_cls: type, model_cls: type, batch: dict) -> tuple[Tensor, object]:
    """``(pad_masks, kv_cache)`` of ``batch``'s prefix, with the base's own ``_preprocess_images`` and
    ``embed_prefix`` (pi0's and pi05's are the same code; each reference passes its own classes)."""
    model = policy.model
    images, img_masks = policy_cls._preprocess_images(policy, batch)
    embs, pad, att = model_cls.embed_prefix(
        model, images, img_masks, batch[OBS_LANGUAGE_TOKENS], batch[OBS_LANGUAGE_ATTENTION_MASK]
    )
    _, kv = model.paligemma_with_expert.forward(
        attention_mask=prepare_attention_masks_4d(make_att_2d_masks(pad, att)),
        position_ids=torch.cumsum(pad, dim=1) - 1,
        past_key_values=None,
        inputs_embeds=[embs, None],
        use_cache=True,
    )
    return pad, kv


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
