"""What the two-pass references of tag_pi0 and tag_pi05 share: the PaliGemma prefix, written only with
LeRobot's own methods, and the vision tower the tests count calls of."""

from __future__ import annotations

import torch
from torch import Tensor

from lerobot.policies.common.vla_utils import make_att_2d_masks, prepare_attention_masks_4d
from lerobot.utils.constants import OBS_LANGUAGE_ATTENTION_MASK, OBS_LANGUAGE_TOKENS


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


def vision_tower(policy):
    """The module that embeds one camera image (the tests count its calls)."""
    return policy.model.paligemma_with_expert.paligemma.model.vision_tower
