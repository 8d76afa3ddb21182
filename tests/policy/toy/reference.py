"""``tag_toy``'s two-pass TAG and plain chunk, written with toy_flow's own methods only."""

from __future__ import annotations

import torch

from lerobot.utils.constants import ACTION, OBS_LANGUAGE_ATTENTION_MASK, OBS_LANGUAGE_TOKENS

from lerobot_tag.guidance.reference import two_pass_euler

from .toy_flow import ToyFlowModel, ToyFlowPolicy


@torch.no_grad()
def two_pass_tag(policy, cond_batch: dict, uncond_batch: dict, guidance_scale: float, noise):
    def prefix(batch):
        images, masks = ToyFlowPolicy.prepare_images(policy, batch)
        embs = [ToyFlowModel.embed_image(policy.model, i) for i in images]
        tokens, lang = batch[OBS_LANGUAGE_TOKENS], batch[OBS_LANGUAGE_ATTENTION_MASK]
        return ToyFlowModel.run_prefix(policy.model, embs, masks, tokens, lang, policy.prepare_state(batch))

    def denoise(p, x, t):
        return ToyFlowModel.denoise_step(policy.model, *p, x, t)

    cfg = policy.config
    x, norms = two_pass_euler(
        denoise, prefix(cond_batch), prefix(uncond_batch), noise, cfg.num_steps, guidance_scale, cfg.guidance_interval
    )
    return x[:, :, : cfg.output_features[ACTION].shape[0]], norms


def plain_chunk(policy, batch: dict, noise, **kwargs):
    return ToyFlowPolicy.predict_action_chunk(policy, batch, noise=noise, **kwargs)


def vision_tower(policy):
    return policy.model.patches
