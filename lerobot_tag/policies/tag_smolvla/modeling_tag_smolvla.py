"""``tag_smolvla``: LeRobot's SmolVLA with Target-Agnostic Guidance at every Euler denoising step.

The guidance itself (2B batching, shared and cached image embeddings, strict loading) is
:mod:`lerobot_tag.guidance`; this module is SmolVLA's adapter to it: SmolVLM image embeddings (scaled
by sqrt(width) as SmolVLA's prefix scales them), SmolVLA's prefix (optional image marker tokens per
camera, language, one state token, padding to ``prefix_length``) built from those embeddings, and
LeRobot's own ``denoise_step``, which crops the KV cache back to the prefix after every step.
Training is SmolVLA's own loss: the counterfactual swap is a processor step.

SmolVLA's ``select_action`` calls ``_get_action_chunk`` directly, so guidance is routed there;
``predict_action_chunk`` stays SmolVLA's own (``_prepare_batch``, the queues, then ``_get_action_chunk``).
"""

import math
from functools import partial

import torch
from torch import Tensor, nn

from lerobot.policies.common.vla_utils import make_att_2d_masks
from lerobot.policies.rtc.modeling_rtc import RTCProcessor
from lerobot.policies.smolvla.modeling_smolvla import SmolVLAPolicy, VLAFlowMatching, pad_tensor

from ...guidance import GuidedSamplerMixin, TAGPolicyMixin
from ...guidance.sampler import first_rows
from .attention import SMOLVLA_ATTENTION, SmolVLAAttentionLayout
from .configuration_tag_smolvla import TAGSmolVLAConfig
from .smolvlm_config import local_smolvlm


class SmolVLAPrefix:
    """The prefix of a 2B batch: its pad masks and the KV cache the expert reads (None without cache)."""

    def __init__(self, pad_masks: Tensor, past_key_values):
        self.pad_masks = pad_masks
        self.past_key_values = past_key_values


class TAGVLAFlowMatching(GuidedSamplerMixin, VLAFlowMatching):
    """SmolVLA's flow-matching model plus the guided sampler.

    The full size is LeRobot's module unchanged. A small size is LeRobot's construction too: only the
    two hub calls of ``SmolVLMWithExpertModel.__init__`` are answered locally (see
    :mod:`.smolvlm_config`), so the parameters are exactly those LeRobot builds for that VLM config.
    """

    def __init__(self, config: TAGSmolVLAConfig, rtc_processor: RTCProcessor | None = None):
        with local_smolvlm(config):
            super().__init__(config, rtc_processor=rtc_processor)

    # --- the TAG adapter ----------------------------------------------------------------------
    def embed_images(self, images: list[Tensor]) -> list[Tensor]:
        """SmolVLM embeddings, times sqrt(width) exactly as ``embed_prefix`` scales them."""
        embs = []
        for img in images:
            emb = self.vlm_with_expert.embed_image(img)
            embs.append(emb * torch.tensor(emb.shape[-1] ** 0.5, dtype=emb.dtype, device=emb.device))
        return embs

    def embed_prefix_from_image_embeddings(
        self,
        img_embs: list[Tensor],
        img_masks: list[Tensor],
        lang_tokens: Tensor,
        lang_masks: Tensor,
        state: Tensor,
    ) -> tuple[Tensor, Tensor, Tensor]:
        """``embed_prefix`` with the (scaled) image embeddings already computed, so they can be shared
        between the branches or cached; the same tokens, masks and padding."""
        embs, pad_masks, att_masks = [], [], []
        for img_emb, img_mask in zip(img_embs, img_masks, strict=True):
            bsize, num_img_embs = img_emb.shape[:2]
            if self.add_image_special_tokens:
                start = self._marker_embeddings(self.global_image_start_token, bsize)
                embs.append(start)
                pad_masks.append(torch.ones(start.shape[:2], dtype=torch.bool, device=start.device))
                att_masks += [0] * start.shape[1]
            embs.append(img_emb)
            pad_masks.append(img_mask[:, None].expand(bsize, num_img_embs))
            att_masks += [0] * num_img_embs
            if self.add_image_special_tokens:
                end = self._marker_embeddings(self.image_end_token, bsize)
                embs.append(end)
                pad_masks.append(torch.ones(end.shape[:2], dtype=torch.bool, device=end.device))
                att_masks += [0] * end.shape[1]
        lang_emb = self.vlm_with_expert.embed_language_tokens(lang_tokens)
        embs.append(lang_emb * math.sqrt(lang_emb.shape[-1]))
        pad_masks.append(lang_masks)
        att_masks += [0] * lang_emb.shape[1]

        state_emb = self.state_proj(state)
        state_emb = state_emb[:, None, :] if state_emb.ndim == 2 else state_emb
        embs.append(state_emb)
        bsize, states_seq_len = state_emb.shape[:2]
        pad_masks.append(torch.ones(bsize, states_seq_len, dtype=torch.bool, device=state_emb.device))
        # Images and language do not attend to the state (nor to the actions).
        att_masks += [1] * states_seq_len

        embs = torch.cat(embs, dim=1)
        pad_masks = torch.cat(pad_masks, dim=1)
        att_masks = torch.tensor(att_masks, dtype=torch.bool, device=pad_masks.device)[None, :]
        if pad_masks.shape[1] < self.prefix_length:
            embs = pad_tensor(embs, self.prefix_length, pad_value=0)
            pad_masks = pad_tensor(pad_masks, self.prefix_length, pad_value=0)
            att_masks = pad_tensor(att_masks, self.prefix_length, pad_value=0)
        return embs, pad_masks, att_masks.expand(bsize, -1)

    def _marker_embeddings(self, tokens: Tensor, bsize: int) -> Tensor:
        device = self.vlm_with_expert.vlm.device
        embs = self.vlm_with_expert.embed_language_tokens(tokens.to(device=device))
        return embs.unsqueeze(0).expand(bsize, -1, -1)

    def _prefix_forward(self, img_embs, img_masks, inputs: dict[str, Tensor]) -> tuple[Tensor, Tensor, object]:
        """The prefix run once through the VLM, as the sampler runs it: the VLM's output hidden states
        (B, prefix, width), the pad masks and the KV cache. ``inputs`` holds ``tokens``, ``masks`` and
        ``state`` (SmolVLA's state is a prefix token)."""
        prefix_embs, pad_masks, att_masks = self.embed_prefix_from_image_embeddings(
            img_embs, img_masks, inputs["tokens"], inputs["masks"], inputs["state"]
        )
        (prefix_out, _), past_key_values = self.vlm_with_expert.forward(
            attention_mask=make_att_2d_masks(pad_masks, att_masks),
            position_ids=torch.cumsum(pad_masks, dim=1) - 1,
            past_key_values=None,
            inputs_embeds=[prefix_embs, None],
            use_cache=self.config.use_cache,
        )
        return prefix_out, pad_masks, past_key_values

    def tag_prefix_cache(self, img_embs, img_masks, inputs: dict[str, Tensor]) -> SmolVLAPrefix:
        """``inputs`` holds ``tokens``, ``masks`` and ``state`` (SmolVLA's state is a prefix token)."""
        _, pad_masks, past_key_values = self._prefix_forward(img_embs, img_masks, inputs)
        return SmolVLAPrefix(pad_masks, past_key_values)

    def tag_prefix_hidden(self, img_embs, img_masks, inputs: dict[str, Tensor]) -> Tensor:
        return self._prefix_forward(img_embs, img_masks, inputs)[0]

    def tag_vlm(self) -> nn.Module:
        return self.vlm_with_expert.vlm

    def tag_cond_prefix(self, prefix: SmolVLAPrefix, bsize: int) -> SmolVLAPrefix:
        # A cache of its own: denoise_step crops the cache it is given in place.
        return SmolVLAPrefix(prefix.pad_masks[:bsize], first_rows(prefix.past_key_values, bsize))

    def tag_denoise(self, prefix: SmolVLAPrefix, x_t: Tensor, timestep: Tensor) -> Tensor:
        # LeRobot's denoise_step crops the cache back to the prefix, so it serves every step.
        return self.denoise_step(
            prefix_pad_masks=prefix.pad_masks,
            past_key_values=prefix.past_key_values,
            x_t=x_t,
            timestep=timestep,
        )


class TAGSmolVLAPolicy(TAGPolicyMixin, SmolVLAPolicy):
    """SmolVLA with Target-Agnostic Guidance (TAG). See :class:`TAGSmolVLAConfig` for the knobs."""

    config_class = TAGSmolVLAConfig
    name = "tag_smolvla"
    tag_model_class = TAGVLAFlowMatching

    # --- the TAG adapter ----------------------------------------------------------------------
    def __init__(self, config: TAGSmolVLAConfig, **kwargs):
        # The annotation is a class, not a string: LeRobot's tests match it against the config type.
        super().__init__(config, **kwargs)

    def tag_attention_layout(self) -> SmolVLAAttentionLayout:
        return SMOLVLA_ATTENTION

    def _tag_preprocess_images(self, batch: dict[str, Tensor]) -> tuple[list[Tensor], list[Tensor]]:
        return self.prepare_images(batch)

    def _tag_finish_actions(self, actions: Tensor) -> Tensor:
        """What ``SmolVLAPolicy._get_action_chunk`` does after sampling."""
        actions = actions[:, :, : self.config.action_feature.shape[0]]
        if self.config.adapt_to_pi_aloha:
            actions = self._pi_aloha_encode_actions(actions)
        return actions

    # --- routing: SmolVLA's entry points, guidance inside _get_action_chunk -------------------
    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], noise: Tensor | None = None, **kwargs) -> Tensor:
        """SmolVLA's own (``_prepare_batch``, the queues), then :meth:`_get_action_chunk`."""
        return SmolVLAPolicy.predict_action_chunk(self, batch, noise, **kwargs)

    def _get_action_chunk(self, batch: dict[str, Tensor], noise: Tensor | None = None, **kwargs) -> Tensor:
        return self._tag_action_chunk(batch, partial(SmolVLAPolicy._get_action_chunk, self), noise=noise, **kwargs)
