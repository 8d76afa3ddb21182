"""Configuration of ``tag_pi0``: LeRobot's pi0 plus Target-Agnostic Guidance.

The TAG fields (``guidance_scale``, ``uncond_mode``, ``counterfactual_prob``, ...) come from
:class:`~lerobot_tag.guidance.config.TAGConfigMixin`; every field is a draccus field, so
``--policy.guidance_scale=1.5`` works in ``lerobot-train`` and ``lerobot-eval``. A plain ``pi0``
config converts with :meth:`TAGPI0Config.from_pi0_config`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from lerobot.configs import PreTrainedConfig
from lerobot.policies.pi0.configuration_pi0 import PI0Config

from ...guidance.config import TAGConfigMixin, UncondMode
from ..common.paligemma import MODEL_SIZES, PALIGEMMA_TOKENIZER, PaliGemmaSizes, apply_paligemma_size
from ..common.tokenizer import TINY_TOKENIZER_NAME

__all__ = ["TAGPI0Config", "UncondMode", "PALIGEMMA_TOKENIZER"]


@PreTrainedConfig.register_subclass("tag_pi0")
@dataclass
class TAGPI0Config(PaliGemmaSizes, TAGConfigMixin, PI0Config):
    tag_model_sizes: ClassVar[tuple[str, ...]] = tuple(MODEL_SIZES)
    tag_base_config: ClassVar[type] = PI0Config
    tag_base_type: ClassVar[str] = "pi0"
    tag_tiny_tokenizer: ClassVar[str] = TINY_TOKENIZER_NAME

    def __post_init__(self):
        super().__post_init__()
        apply_paligemma_size(self)

    @classmethod
    def from_pi0_config(cls, config: PI0Config, **overrides) -> TAGPI0Config:
        """A tag_pi0 config with every pi0 field of ``config`` (for loading plain pi0 checkpoints)."""
        return cls.from_base_config(config, **overrides)
