"""``tag_pi05``: LeRobot's pi0.5 with Target-Agnostic Guidance at every Euler denoising step.

pi05's adapter to :mod:`lerobot_tag.guidance`: SigLIP embeddings and the PaliGemma prefix are
pi0's (shared in ``policies/common/paligemma.py``); the state is already in the prompt tokens (both
branches share them), and pi05's denoise step takes no state: its expert reads the time through
adaRMS. The KV cache is cloned per step by pi05's own ``denoise_step``.
"""

from torch import Tensor, nn

from lerobot.policies.pi05.modeling_pi05 import PaliGemmaWithExpertModel, PI05Policy, PI05Pytorch
from lerobot.policies.rtc.modeling_rtc import RTCProcessor

from ...guidance import GuidedSamplerMixin, TAGPolicyMixin
from ..common.paligemma import PaliGemmaPrefix, PaliGemmaPrefixAdapter, fix_openpi_state_dict, init_small_pi_model
from ..common.paligemma_attention import PALIGEMMA_ATTENTION, PaliGemmaAttentionLayout
from .configuration_tag_pi05 import TAGPI05Config


class TAGPI05Pytorch(PaliGemmaPrefixAdapter, GuidedSamplerMixin, PI05Pytorch):
    """pi05's flow-matching model plus the guided sampler; the full size is LeRobot's model unchanged."""

    def __init__(self, config: TAGPI05Config, rtc_processor: RTCProcessor | None = None):
        if config.size is None:
            super().__init__(config, rtc_processor=rtc_processor)
            return
        init_small_pi_model(
            self,
            config,
            rtc_processor,
            PaliGemmaWithExpertModel,
            lambda width: {
                "time_mlp_in": nn.Linear(width, width),
                "time_mlp_out": nn.Linear(width, width),
            },
            expert_adarms=True,
        )

    def tag_denoise(self, prefix: PaliGemmaPrefix, x_t: Tensor, timestep: Tensor) -> Tensor:
        return self.denoise_step(prefix.pad_masks, prefix.past_key_values, x_t, timestep)


class TAGPI05Policy(TAGPolicyMixin, PI05Policy):
    """pi0.5 with Target-Agnostic Guidance (TAG). See :class:`TAGPI05Config` for the knobs."""

    config_class = TAGPI05Config
    tag_model_class = TAGPI05Pytorch
    name = "tag_pi05"
    _tag_fix_state_dict = fix_openpi_state_dict
    tag_state_input = False  # pi05's processor wrote the state into the prompt tokens

    def __init__(self, config: TAGPI05Config, **kwargs):
        # The annotation is a class, not a string: LeRobot's tests match it against the config type.
        super().__init__(config, **kwargs)

    def tag_attention_layout(self) -> PaliGemmaAttentionLayout:
        return PALIGEMMA_ATTENTION
