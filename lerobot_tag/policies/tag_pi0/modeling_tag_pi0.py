"""``tag_pi0``: LeRobot's pi0 with Target-Agnostic Guidance at every Euler denoising step.

The guidance itself (2B batching, shared and cached image embeddings, the w == 1 shortcut, strict
loading) is :mod:`lerobot_tag.guidance`; this module is pi0's adapter to it: SigLIP embeddings and
the PaliGemma prefix (shared with pi05), and pi0's denoise step, whose expert also reads the state
token. Training is pi0's own loss: the counterfactual swap is a processor step.
"""

from torch import Tensor, nn

from lerobot.policies.pi0.modeling_pi0 import PaliGemmaWithExpertModel, PI0Policy, PI0Pytorch
from lerobot.policies.rtc.modeling_rtc import RTCProcessor

from ...guidance import GuidedSamplerMixin, TAGPolicyMixin
from ..common.paligemma import PaliGemmaPrefix, PaliGemmaPrefixAdapter, fix_openpi_state_dict, init_small_pi_model
from ..common.paligemma_attention import PALIGEMMA_ATTENTION, PaliGemmaAttentionLayout
from .configuration_tag_pi0 import TAGPI0Config


class TAGPI0Pytorch(PaliGemmaPrefixAdapter, GuidedSamplerMixin, PI0Pytorch):
    """pi0's flow-matching model plus the guided sampler; the full size is LeRobot's model unchanged."""

    def __init__(self, config: TAGPI0Config, rtc_processor: RTCProcessor | None = None):
        if config.size is None:
            super().__init__(config, rtc_processor=rtc_processor)
            return
        init_small_pi_model(
            self,
            config,
            rtc_processor,
            PaliGemmaWithExpertModel,
            lambda width: {
                "state_proj": nn.Linear(config.max_state_dim, width),
                "action_time_mlp_in": nn.Linear(2 * width, width),
                "action_time_mlp_out": nn.Linear(width, width),
            },
        )

    def tag_denoise(self, prefix: PaliGemmaPrefix, x_t: Tensor, timestep: Tensor) -> Tensor:
        # pi0's denoise_step clones the prefix KV cache itself, so the cache serves every step.
        return self.denoise_step(prefix.inputs["state"], prefix.pad_masks, prefix.past_key_values, x_t, timestep)


class TAGPI0Policy(TAGPolicyMixin, PI0Policy):
    """pi0 with Target-Agnostic Guidance (TAG). See :class:`TAGPI0Config` for the knobs."""

    config_class = TAGPI0Config
    tag_model_class = TAGPI0Pytorch
    name = "tag_pi0"
    _tag_fix_state_dict = fix_openpi_state_dict

    def __init__(self, config: TAGPI0Config, **kwargs):
        # The annotation is a class, not a string: LeRobot's tests match it against the config type.
        super().__init__(config, **kwargs)

    def tag_attention_layout(self) -> PaliGemmaAttentionLayout:
        return PALIGEMMA_ATTENTION
