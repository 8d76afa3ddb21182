"""The naive two-pass TAG for SmolVLA and SmolVLA's plain chunk, written only with LeRobot's own SmolVLA methods.

Two prefixes (two KV caches: ``denoise_step`` crops a cache in place, so each branch needs its own)
and two expert calls per Euler step (see :mod:`lerobot_tag.guidance.reference`): the correctness
reference of the batched sampler; not used at inference. It does what ``SmolVLAPolicy.predict_action_chunk``
does around the sampler (``_prepare_batch``, unpadding, the aloha encoding).
"""

from __future__ import annotations

import torch
from torch import Tensor

from lerobot.policies.common.vla_utils import make_att_2d_masks
from lerobot.policies.smolvla.modeling_smolvla import SmolVLAPolicy, VLAFlowMatching
from lerobot.utils.constants import OBS_LANGUAGE_ATTENTION_MASK, OBS_LANGUAGE_TOKENS, OBS_STATE

from ...guidance.reference import two_pass_euler


@torch.no_grad()
def two_pass_tag(
    policy: SmolVLAPolicy, cond_batch: dict, uncond_batch: dict, guidance_scale: float, noise: Tensor
) -> tuple[Tensor, Tensor]:
    """``(actions, residual_norms)``: actions (B, chunk, action_dim), norms (num_steps, B)."""
    model = policy.model

    def prefix(batch):
        # _prepare_batch changes the state in place (aloha): work on a copy.
        batch = SmolVLAPolicy._prepare_batch(policy, {**batch, OBS_STATE: batch[OBS_STATE].clone()})
        images, img_masks = SmolVLAPolicy.prepare_images(policy, batch)
        state = SmolVLAPolicy.prepare_state(policy, batch)
        embs, pad, att = VLAFlowMatching.embed_prefix(
            model, images, img_masks, batch[OBS_LANGUAGE_TOKENS], batch[OBS_LANGUAGE_ATTENTION_MASK], state=state
        )
        _, kv = model.vlm_with_expert.forward(
            attention_mask=make_att_2d_masks(pad, att),
            position_ids=torch.cumsum(pad, dim=1) - 1,
            past_key_values=None,
            inputs_embeds=[embs, None],
            use_cache=policy.config.use_cache,
        )
        return pad, kv

    def denoise(pad_kv, x, t):
        return VLAFlowMatching.denoise_step(model, pad_kv[0], pad_kv[1], x, t)

    x, norms = two_pass_euler(
        denoise,
        prefix(cond_batch),
        prefix(uncond_batch),
        noise,
        policy.config.num_steps,
        guidance_scale,
        policy.config.guidance_interval,
    )
    actions = x[:, :, : policy.config.action_feature.shape[0]]
    if policy.config.adapt_to_pi_aloha:
        actions = SmolVLAPolicy._pi_aloha_encode_actions(policy, actions)
    return actions, norms


def plain_chunk(policy, batch: dict, noise: Tensor, **kwargs) -> Tensor:
    """LeRobot's own SmolVLA chunk (its ``predict_action_chunk`` calls the TAG ``_get_action_chunk``, so go to
    LeRobot's), on the TAG policy with the same weights and noise: what w = 1 must equal."""
    return SmolVLAPolicy._get_action_chunk(policy, SmolVLAPolicy._prepare_batch(policy, batch), noise, **kwargs)


def vision_tower(policy):
    """The module that embeds one camera image (the tests count its calls)."""
    return policy.model.vlm_with_expert.get_vlm_model().vision_model
