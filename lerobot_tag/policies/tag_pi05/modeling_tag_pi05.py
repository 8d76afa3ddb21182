"""``tag_pi05``: LeRobot's pi0.5 with Target-Agnostic Guidance at every Euler denoising step.

pi05's adapter to :mod:`lerobot_tag.guidance`: SigLIP embeddings and the PaliGemma prefix are
pi0's (shared in ``policies/common/paligemma.py``); the state is already in the prompt tokens (both
branches share them), and pi05's denoise step takes no state: its expert reads the time through
adaRMS. The KV cache is cloned per step by pi05's own ``denoise_step``.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from lerobot.policies.pi05.modeling_pi05 import PaliGemmaWithExpertModel, PI05Policy, PI05Pytorch
from lerobot.policies.rtc.modeling_rtc import RTCProcessor
from lerobot.utils.constants import OBS_LANGUAGE_ATTENTION_MASK, OBS_LANGUAGE_TOKENS

from ...guidance import GuidedSamplerMixin, TAGPolicyMixin
from ..common.paligemma import PaliGemmaPrefix, PaliGemmaPrefixAdapter, init_sized_paligemma_with_expert
from ..common.tokenizer import load_tokenizer
from .configuration_tag_pi05 import TAGPI05Config


class TAGPI05Pytorch(PaliGemmaPrefixAdapter, GuidedSamplerMixin, PI05Pytorch):
    """pi05's flow-matching model plus the guided sampler; the full size is LeRobot's model unchanged."""

    def __init__(self, config: TAGPI05Config, rtc_processor: RTCProcessor | None = None):
        size = config.size
        if size is None:
            super().__init__(config, rtc_processor=rtc_processor)
            return
        # PI05Pytorch.__init__ always builds the 2B shapes, so a small size assembles the same modules.
        nn.Module.__init__(self)
        self.config = config
        self.rtc_processor = rtc_processor
        if config.image_resolution[0] != config.image_resolution[1]:
            raise ValueError(f"PaliGemma expects square images, got image_resolution={config.image_resolution}")
        self.paligemma_with_expert = PaliGemmaWithExpertModel.__new__(PaliGemmaWithExpertModel)
        init_sized_paligemma_with_expert(
            self.paligemma_with_expert,
            size,
            vocab_size=len(load_tokenizer(config.resolved_tokenizer_name)),
            precision=config.dtype,
            image_size=config.image_resolution[0],
            freeze_vision_encoder=config.freeze_vision_encoder,
            train_expert_only=config.train_expert_only,
            expert_adarms=True,
        )
        width = size.expert.width
        self.action_in_proj = nn.Linear(config.max_action_dim, width)
        self.action_out_proj = nn.Linear(width, config.max_action_dim)
        self.time_mlp_in = nn.Linear(width, width)
        self.time_mlp_out = nn.Linear(width, width)
        self.gradient_checkpointing_enabled = False
        if config.compile_model:
            torch.set_float32_matmul_precision("high")
            self.sample_actions = torch.compile(self.sample_actions, mode=config.compile_mode)
            self.forward = torch.compile(self.forward, mode=config.compile_mode)

    def tag_denoise(self, prefix: PaliGemmaPrefix, x_t: Tensor, timestep: Tensor) -> Tensor:
        return self.denoise_step(prefix.pad_masks, prefix.past_key_values, x_t, timestep)


class TAGPI05Policy(TAGPolicyMixin, PI05Policy):
    """pi0.5 with Target-Agnostic Guidance (TAG). See :class:`TAGPI05Config` for the knobs."""

    config_class = TAGPI05Config
    name = "tag_pi05"
    tag_lerobot_extra = "pi"

    def _tag_build_model(self, config: TAGPI05Config) -> TAGPI05Pytorch:
        return TAGPI05Pytorch(config, rtc_processor=self.rtc_processor)

    def _tag_prefix_inputs(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        return {"tokens": batch[OBS_LANGUAGE_TOKENS], "masks": batch[OBS_LANGUAGE_ATTENTION_MASK]}

    def _tag_fix_state_dict(self, state_dict: dict[str, Tensor]) -> dict[str, Tensor]:
        state_dict = self._fix_pytorch_state_dict_keys(state_dict, self.config)
        return {k if k.startswith("model.") else f"model.{k}": v for k, v in state_dict.items()}
