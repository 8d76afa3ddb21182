"""Configuration of ``tag_smolvla``: LeRobot's SmolVLA plus Target-Agnostic Guidance.

The TAG fields (``guidance_scale``, ``uncond_mode``, ``counterfactual_prob``, ...) come from
:class:`~lerobot_tag.guidance.config.TAGConfigMixin`; every SmolVLA field stays a draccus field. The
full size is LeRobot's SmolVLA (``HuggingFaceTB/SmolVLM2-500M-Video-Instruct`` and LeRobot's
defaults). ``model_size=tiny`` builds a small SmolVLM in code (no hub access) and trains it from
scratch, so unlike SmolVLA's fine-tuning defaults it trains the vision encoder and the VLM.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from lerobot.configs import PreTrainedConfig
from lerobot.policies.smolvla.configuration_smolvla import SmolVLAConfig

from ...guidance.config import TAGConfigMixin, UncondMode, base_defaults, fill_size_defaults
from .smolvlm_config import MODEL_SIZES, TINY_SMOLVLA_TOKENIZER_NAME, TINY_SMOLVLM_NAME, SmolVLMSize

__all__ = ["TAGSmolVLAConfig", "UncondMode", "SMOLVLM_HUB_NAME"]

SMOLVLM_HUB_NAME = SmolVLAConfig.vlm_model_name
# The SmolVLA fields a model size sets: None in TAGSmolVLAConfig means "this size's value".
_SIZED_FIELDS = ("tokenizer_max_length", "num_vlm_layers", "freeze_vision_encoder", "train_expert_only")
_BASE_DEFAULTS = base_defaults(SmolVLAConfig, _SIZED_FIELDS)
# The one sized field on the old rule: a small size replaces only this default (None means "no resizing").
_BASE_RESIZE = SmolVLAConfig.resize_imgs_with_padding


def expert_layer_routing_is_consistent(num_vlm_layers: int, num_expert_layers: int, every_n: int) -> bool:
    """Whether LeRobot's SmolVLA builds and runs the same attention kind for each expert layer.

    ``SmolVLMWithExpertModel.__init__`` gives an expert layer cross-attention projections by its own
    index (``expert_idx % self_attn_every_n_layers != 0``), while ``forward`` picks self- or
    cross-attention by the VLM layer index that uses it (VLM layer ``i`` uses expert layer
    ``i // (num_vlm_layers // num_expert_layers)``). With fewer expert than VLM layers the two can
    disagree (e.g. 16 VLM layers, 8 expert layers, every 2nd layer self-attention), and then an expert
    layer's projections get inputs of the wrong width.
    """
    if num_expert_layers <= 0 or num_expert_layers == num_vlm_layers or every_n <= 0:
        return True
    step = num_vlm_layers // num_expert_layers
    return all((i % every_n == 0) == ((i // step) % every_n == 0) for i in range(0, num_vlm_layers, step))


@PreTrainedConfig.register_subclass("tag_smolvla")
@dataclass
class TAGSmolVLAConfig(TAGConfigMixin, SmolVLAConfig):
    tag_model_sizes: ClassVar[tuple[str, ...]] = tuple(MODEL_SIZES)
    tag_base_config: ClassVar[type] = SmolVLAConfig
    tag_base_type: ClassVar[str] = "smolvla"
    tag_steps_field: ClassVar[str] = "num_steps"

    # None: the model size's value (the full size: SmolVLA's 48 tokens, 16 VLM layers and its fine-tuning
    # freezes; tiny: its own prompt length and depth, and the vision encoder and VLM trained, since it trains
    # from scratch, apart from what LeRobot's set_requires_grad always freezes: the last text layer, the final
    # norm and lm_head, docs/policy.md). An
    # explicit value is kept, whatever the size. (resize_imgs_with_padding keeps SmolVLA's default and
    # None = no resizing; a small size replaces only that default (512, 512).)
    tokenizer_max_length: int | None = None
    num_vlm_layers: int | None = None
    freeze_vision_encoder: bool | None = None
    train_expert_only: bool | None = None

    def __post_init__(self):
        super().__post_init__()
        self._apply_size()
        self._check_expert_layers()

    @property
    def size(self) -> SmolVLMSize | None:
        """The small-model shapes, or None for LeRobot's full SmolVLA."""
        return MODEL_SIZES.get(self.model_size)

    @property
    def resolved_tokenizer_name(self) -> str:
        if self.tokenizer_name:
            return self.tokenizer_name
        return self.vlm_model_name if self.size is None else TINY_SMOLVLA_TOKENIZER_NAME

    def _apply_size(self) -> None:
        """Fill the sized fields left unset with the size's values (SmolVLA's defaults for the full size)."""
        size = self.size
        if size is None:
            fill_size_defaults(self, _BASE_DEFAULTS)
            return
        if self.vlm_model_name in (SMOLVLM_HUB_NAME, TINY_SMOLVLM_NAME):
            self.vlm_model_name = TINY_SMOLVLM_NAME
        else:
            raise ValueError(
                f"model_size={self.model_size} builds its own small VLM, but "
                f"vlm_model_name={self.vlm_model_name!r} names another one; leave --policy.vlm_model_name unset, "
                "or use --policy.model_size=full."
            )
        if self.load_vlm_weights:
            raise ValueError(
                f"load_vlm_weights=True loads pretrained {self.vlm_model_name} weights, but model_size="
                f"{self.model_size} is trained from scratch; use --policy.model_size=full to fine-tune SmolVLM."
            )
        if self.resize_imgs_with_padding is not None and tuple(self.resize_imgs_with_padding) == _BASE_RESIZE:
            self.resize_imgs_with_padding = (size.image_size, size.image_size)
        fill_size_defaults(
            self,
            {
                "tokenizer_max_length": size.tokenizer_max_length,
                "num_vlm_layers": size.num_vlm_layers,
                "freeze_vision_encoder": False,  # trained from scratch (LeRobot still freezes the last text layer)
                "train_expert_only": False,
            },
        )
        size.check_image_size(self.resize_imgs_with_padding, self.model_size)

    def _check_expert_layers(self) -> None:
        num_vlm = self.num_vlm_layers
        if num_vlm <= 0 and self.size is not None:
            num_vlm = self.size.num_vlm_layers  # the small VLM's whole depth
        num_expert = self.num_expert_layers
        if num_vlm <= 0 or num_expert <= 0:
            return  # the expert has as many layers as the VLM
        if num_vlm % num_expert:
            raise ValueError(
                f"num_expert_layers={num_expert} must divide num_vlm_layers={num_vlm}; use "
                "--policy.num_expert_layers=-1 (as many expert layers as VLM layers)."
            )
        if not expert_layer_routing_is_consistent(num_vlm, num_expert, self.self_attn_every_n_layers) and (
            "cross" in self.attention_mode
        ):
            raise ValueError(
                f"num_expert_layers={num_expert} < num_vlm_layers={num_vlm} with attention_mode="
                f"{self.attention_mode!r} and self_attn_every_n_layers={self.self_attn_every_n_layers} "
                "hits a LeRobot SmolVLA bug: SmolVLMWithExpertModel gives expert layers cross-attention "
                "projections by the expert layer index, but forward chooses self- or cross-attention by the "
                "VLM layer index, so training and sampling crash with a shape mismatch. Use "
                "--policy.num_expert_layers=-1 (any value <= 0: as many expert layers as VLM layers, "
                "LeRobot's default)."
            )
