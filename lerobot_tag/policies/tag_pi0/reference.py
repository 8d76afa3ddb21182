"""The naive two-pass TAG, written only with LeRobot's own pi0 methods.

Two prefixes (two KV caches) and two expert calls per Euler step, as RLinf's CFG for pi0 does. It
is the correctness reference of the batched sampler in ``modeling_tag_pi0`` and the 2.0x baseline
of ``benchmarks/guidance_overhead.py``; it is not used at inference.
"""

from __future__ import annotations

import torch
from torch import Tensor

from lerobot.policies.common.vla_utils import make_att_2d_masks, prepare_attention_masks_4d
from lerobot.policies.pi0.modeling_pi0 import PI0Policy, PI0Pytorch
from lerobot.utils.constants import ACTION, OBS_LANGUAGE_ATTENTION_MASK, OBS_LANGUAGE_TOKENS


@torch.no_grad()
def two_pass_tag(
    policy: PI0Policy, cond_batch: dict, uncond_batch: dict, guidance_scale: float, noise: Tensor
) -> tuple[Tensor, Tensor]:
    """``(actions, residual_norms)``: actions (B, chunk, action_dim), norms (num_steps, B)."""
    model = policy.model

    def prefix(batch):
        images, img_masks = PI0Policy._preprocess_images(policy, batch)
        embs, pad, att = PI0Pytorch.embed_prefix(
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

    state = policy.prepare_state(cond_batch)
    pad_c, kv_c = prefix(cond_batch)
    pad_u, kv_u = prefix(uncond_batch)
    steps = policy.config.num_inference_steps
    dt = -1.0 / steps
    x, norms = noise, []
    for step in range(steps):
        t = torch.full((noise.shape[0],), 1.0 + step * dt, device=noise.device)
        v_c = PI0Pytorch.denoise_step(model, state, pad_c, kv_c, x, t)
        v_u = PI0Pytorch.denoise_step(model, state, pad_u, kv_u, x, t)
        norms.append((v_c - v_u).flatten(1).norm(dim=1))
        x = x + dt * (v_u + guidance_scale * (v_c - v_u))
    return x[:, :, : policy.config.output_features[ACTION].shape[0]], torch.stack(norms)
