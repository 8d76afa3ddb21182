"""Configuration of ``tag_pi05``: LeRobot's pi0.5 plus Target-Agnostic Guidance.

The TAG fields come from :class:`~lerobot_tag.guidance.config.TAGConfigMixin`, every pi05 field
works as in pi05. ``model_size=tiny`` shares tag_pi0's tiny PaliGemma shapes (the expert gains
pi05's adaRMS time conditioning) and a word tokenizer that also covers pi05's prompt: the state is
written into the prompt as bins 0-255 (``Task: ..., State: 12 200 ...;\\nAction: ``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from lerobot.configs import PreTrainedConfig
from lerobot.policies.pi05.configuration_pi05 import PI05Config

from ...guidance.config import TAGConfigMixin
from ..common.paligemma import MODEL_SIZES, PaliGemmaSizes, apply_paligemma_size
from ..common.tokenizer import TINY_PI05_TOKENIZER_NAME

# "task : <instruction> , state : <one bin per state dim> ; action :" for short instructions.
TINY_PI05_TOKENIZER_MAX_LENGTH = 32


@PreTrainedConfig.register_subclass("tag_pi05")
@dataclass
class TAGPI05Config(PaliGemmaSizes, TAGConfigMixin, PI05Config):
    tag_model_sizes: ClassVar[tuple[str, ...]] = tuple(MODEL_SIZES)
    tag_base_config: ClassVar[type] = PI05Config
    tag_base_type: ClassVar[str] = "pi05"
    tag_tiny_tokenizer: ClassVar[str] = TINY_PI05_TOKENIZER_NAME

    def __post_init__(self):
        super().__post_init__()
        apply_paligemma_size(self, TINY_PI05_TOKENIZER_MAX_LENGTH)
