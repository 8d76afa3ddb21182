"""The naive two-pass TAG for pi05, written only with LeRobot's own pi05 methods.

Two prefixes (two KV caches) and two expert calls per Euler step (see
:mod:`lerobot_tag.guidance.reference`): the correctness reference of the batched sampler and the
~2x baseline of ``benchmarks/guidance_overhead.py``; not used at inference.
"""

from __future__ import annotations

import torch
from torch import Tensor

from lerobot.policies.common.vla_utils import make_att_2d_masks, prepare_attention_masks_4d
from lerobot.policies.pi05.modeling_pi05 import PI05Policy, PI05Pytorch
from lerobot.utils.constants import ACTION, OBS_LANGUAGE_ATTENTION_MASK, OBS_LANGUAGE_TOKENS

from ...guidance.reference import two_pass_euler


@torch.no_grad()
def two_pass_tag(
    policy: PI05Policy, cond_batch: dict, uncond_batch: dict, guidance_scale: float, noise: Tensor
) -> tuple[Tensor, Tensor]:
    """``(actions, residual_norms)``: actions (B, chunk, action_dim), norms (num_steps, B)."""
    model = policy.model

    def prefix(batch):
        images, img_masks = PI05Policy._preprocess_images(policy, batch)
        embs, pad, att = PI05Pytorch.embed_prefix(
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

    def denoise(pad_kv, x, t):
        return PI05Pytorch.denoise_step(model, *pad_kv, x, t)

    x, norms = two_pass_euler(
        denoise, prefix(cond_batch), prefix(uncond_batch), noise, policy.config.num_inference_steps, guidance_scale
    )
    return x[:, :, : policy.config.output_features[ACTION].shape[0]], norms
