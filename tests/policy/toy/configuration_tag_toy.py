"""``tag_toy``'s config: the TAG fields over toy_flow's."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from lerobot.configs import PreTrainedConfig

from lerobot_tag.guidance import TAGConfigMixin
from lerobot_tag.policies.common.tokenizer import TINY_TOKENIZER_NAME

from .toy_flow import ToyFlowConfig


@PreTrainedConfig.register_subclass("tag_toy")
@dataclass
class TAGToyConfig(TAGConfigMixin, ToyFlowConfig):
    tag_model_sizes: ClassVar[tuple[str, ...]] = ("tiny",)  # one size, also called tiny
    tag_base_config: ClassVar[type] = ToyFlowConfig
    tag_base_type: ClassVar[str] = "toy_flow"
    tag_steps_field: ClassVar[str] = "num_steps"

    @property
    def resolved_tokenizer_name(self) -> str:
        return self.tokenizer_name or TINY_TOKENIZER_NAME
