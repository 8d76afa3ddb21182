"""pi0 and pi05 share PaliGemma + a Gemma action expert: their small sizes and prefix adapter live here.

LeRobot's ``PaliGemmaWithExpertModel`` (pi0's and pi05's own copies) hard-codes the PaliGemma 2B
shapes (257k vocabulary, SigLIP So400m, a 2048-wide projector) and its joint attention assumes 8
heads. A small size keeps every class and code path of LeRobot's model and only changes widths,
depths, the vision tower, the vocabulary and the image resolution; :func:`init_sized_paligemma_with_expert`
builds the modules from these numbers. :class:`PaliGemmaPrefixAdapter` is the part of the TAG
adapter pi0 and pi05 have in common: SigLIP embeddings and one prefix forward into a KV cache.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import torch
from torch import Tensor, nn

from lerobot.policies.common.vla_utils import make_att_2d_masks, prepare_attention_masks_4d
from lerobot.policies.pi0.modeling_pi0 import (
    CONFIG_MAPPING,
    GemmaConfig,
    PaliGemmaForConditionalGenerationWithPiGemma,
    PiGemmaForCausalLM,
)

from ...guidance.config import base_defaults, fill_size_defaults
from ...guidance.sampler import first_rows
from .tokenizer import load_tokenizer

PALIGEMMA_TOKENIZER = "google/paligemma-3b-pt-224"
# LeRobot's joint attention reshapes to ``1 * 8 * head_dim`` (compute_layer_complete).
PI0_JOINT_ATTENTION_HEADS = 8


# The base fields a pi0 / pi05 model size sets (see :class:`PaliGemmaSizes`).
PALIGEMMA_SIZED_FIELDS = ("image_resolution", "tokenizer_max_length")


@dataclass(frozen=True)
class VisionSize:
    hidden_size: int
    num_hidden_layers: int
    num_attention_heads: int
    intermediate_size: int
    patch_size: int


@dataclass(frozen=True)
class ModelSize:
    """Every shape a small pi0 / pi05 needs; ``vocab_size`` comes from its locally built tokenizer."""

    vlm: GemmaConfig
    expert: GemmaConfig
    vision: VisionSize
    image_resolution: tuple[int, int]
    tokenizer_max_length: int

    def __post_init__(self):
        for name, g in (("vlm", self.vlm), ("expert", self.expert)):
            if g.num_heads != PI0_JOINT_ATTENTION_HEADS:
                raise ValueError(
                    f"{name}.num_heads={g.num_heads}: LeRobot's pi0 joint attention needs exactly "
                    f"{PI0_JOINT_ATTENTION_HEADS} heads."
                )
        if self.vlm.head_dim != self.expert.head_dim or self.vlm.num_kv_heads != self.expert.num_kv_heads:
            raise ValueError("the VLM and the action expert must share head_dim and num_kv_heads")
        if self.image_resolution[0] % self.vision.patch_size:
            raise ValueError("image resolution must be a multiple of the vision patch size")


MODEL_SIZES: dict[str, ModelSize] = {
    # 4.4M parameters (an fp32 checkpoint under 18 MB): 64 px images with patch 16 (16 tokens per
    # camera), 4-layer towers.
    "tiny": ModelSize(
        vlm=GemmaConfig(width=192, depth=4, mlp_dim=512, num_heads=8, num_kv_heads=1, head_dim=32),
        expert=GemmaConfig(width=128, depth=4, mlp_dim=512, num_heads=8, num_kv_heads=1, head_dim=32),
        vision=VisionSize(
            hidden_size=192, num_hidden_layers=4, num_attention_heads=4, intermediate_size=512, patch_size=16
        ),
        image_resolution=(64, 64),
        tokenizer_max_length=16,
    ),
}


def apply_paligemma_size(config, tiny_tokenizer_max_length: int | None = None) -> None:
    """Fill the resolution and prompt length left unset with the size's values (``tokenizer_max_length``:
    ``tiny_tokenizer_max_length`` if given, else the size's), the base policy's defaults for the full size."""
    size = config.size
    if size is None:
        fill_size_defaults(config, base_defaults(config.tag_base_config, PALIGEMMA_SIZED_FIELDS))
        return
    fill_size_defaults(
        config,
        {
            "image_resolution": size.image_resolution,
            "tokenizer_max_length": tiny_tokenizer_max_length or size.tokenizer_max_length,
        },
    )
    if config.image_resolution[0] % size.vision.patch_size:
        raise ValueError(
            f"image_resolution {config.image_resolution} is not a multiple of the patch size "
            f"{size.vision.patch_size} of model_size={config.model_size}."
        )


def init_sized_paligemma_with_expert(
    module: nn.Module,
    size: ModelSize,
    vocab_size: int,
    precision: str = "float32",
    image_size: int = 64,
    freeze_vision_encoder: bool = False,
    train_expert_only: bool = False,
    expert_adarms: bool = False,
) -> None:
    """Initialise ``module`` (an instance of pi0's or pi05's ``PaliGemmaWithExpertModel``, whose own
    ``__init__`` builds the 2B shapes) with the modules of ``size``. ``expert_adarms``: pi05's expert,
    whose norms take the time embedding (adaRMS, conditioned at the expert width)."""
    nn.Module.__init__(module)
    module.freeze_vision_encoder = freeze_vision_encoder
    module.train_expert_only = train_expert_only
    vlm, expert, vision = size.vlm, size.expert, size.vision

    vlm_config = CONFIG_MAPPING["paligemma"](
        vision_config={
            "hidden_size": vision.hidden_size,
            "intermediate_size": vision.intermediate_size,
            "num_hidden_layers": vision.num_hidden_layers,
            "num_attention_heads": vision.num_attention_heads,
            "patch_size": vision.patch_size,
            "image_size": image_size,
            "vision_use_head": False,
        },
        text_config={
            "hidden_size": vlm.width,
            "intermediate_size": vlm.mlp_dim,
            "num_attention_heads": vlm.num_heads,
            "head_dim": vlm.head_dim,
            "num_hidden_layers": vlm.depth,
            "num_key_value_heads": vlm.num_kv_heads,
            "hidden_activation": "gelu_pytorch_tanh",
            "vocab_size": vocab_size,
        },
        # The projector maps SigLIP features to the VLM width (LeRobot fixes it at 2048).
        projection_dim=vlm.width,
        hidden_size=vlm.width,
        vocab_size=vocab_size,
        image_token_index=vocab_size,
    )
    vlm_config.text_config.dtype = "float32"
    # Built untied (PaliGemma's own tie is not applied by this construction): say so (see fix_openpi_state_dict).
    vlm_config.text_config.tie_word_embeddings = False
    vlm_config.text_config.use_adarms = False
    vlm_config.text_config.adarms_cond_dim = None
    vlm_config.vision_config.projector_hidden_act = "gelu_fast"
    vlm_config.vision_config.dtype = "float32"

    expert_config = CONFIG_MAPPING["gemma"](
        head_dim=expert.head_dim,
        hidden_size=expert.width,
        intermediate_size=expert.mlp_dim,
        num_attention_heads=expert.num_heads,
        num_hidden_layers=expert.depth,
        num_key_value_heads=expert.num_kv_heads,
        vocab_size=vocab_size,
        hidden_activation="gelu_pytorch_tanh",
        dtype="float32",
        use_adarms=expert_adarms,
        adarms_cond_dim=expert.width if expert_adarms else None,
    )

    module.paligemma = PaliGemmaForConditionalGenerationWithPiGemma(config=vlm_config)
    module.gemma_expert = PiGemmaForCausalLM(config=expert_config)
    module.gemma_expert.model.embed_tokens = None
    module.to_bfloat16_for_selected_params(precision)
    module._set_requires_grad()


def init_small_pi_model(
    module: nn.Module,
    config,
    rtc_processor,
    paligemma_cls: type,
    own_layers: Callable[[int], dict[str, nn.Module]],
    expert_adarms: bool = False,
) -> None:
    """What ``PI0Pytorch.__init__`` / ``PI05Pytorch.__init__`` do, at ``config.size`` (their own
    ``__init__`` always builds the 2B shapes): the PaliGemma + expert modules of ``paligemma_cls``
    (pi0's or pi05's class), the action projections, and the layers each base adds itself
    (``own_layers(expert_width)``: pi0's state and action-time MLP, pi05's time MLP)."""
    size = config.size
    nn.Module.__init__(module)
    module.config = config
    module.rtc_processor = rtc_processor
    if config.image_resolution[0] != config.image_resolution[1]:
        raise ValueError(f"PaliGemma expects square images, got image_resolution={config.image_resolution}")
    module.paligemma_with_expert = paligemma_cls.__new__(paligemma_cls)
    init_sized_paligemma_with_expert(
        module.paligemma_with_expert,
        size,
        vocab_size=len(load_tokenizer(config.resolved_tokenizer_name)),
        precision=config.dtype,
        image_size=config.image_resolution[0],
        freeze_vision_encoder=config.freeze_vision_encoder,
        train_expert_only=config.train_expert_only,
        expert_adarms=expert_adarms,
    )
    width = size.expert.width
    module.action_in_proj = nn.Linear(config.max_action_dim, width)
    module.action_out_proj = nn.Linear(width, config.max_action_dim)
    for name, layer in own_layers(width).items():
        setattr(module, name, layer)
    module.gradient_checkpointing_enabled = False
    if config.compile_model:
        torch.set_float32_matmul_precision("high")
        module.sample_actions = torch.compile(module.sample_actions, mode=config.compile_mode)
        module.forward = torch.compile(module.forward, mode=config.compile_mode)


class _DropPatchEmbeddingNotes(logging.Filter):
    """LeRobot's key fixer warns "Vision embedding key might need handling" for every ``patch_embedding``
    key of every checkpoint and then keeps the key as it is; with strict loading after it, a key that
    really needed handling fails loudly, so that warning is noise."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not record.getMessage().startswith("Vision embedding key might need handling")


EMBED_TOKENS = "model.paligemma_with_expert.paligemma.model.language_model.embed_tokens.weight"


def fix_openpi_state_dict(policy, state_dict: dict[str, Tensor]) -> dict[str, Tensor]:
    """A pi0 / pi05 checkpoint's keys as the module names them: the base policy's own key fixer (openpi
    names) and the ``model.`` prefix. Used as the policies' ``_tag_fix_state_dict``.

    LeRobot's fixer also writes a copy of PaliGemma's ``lm_head`` as the token embeddings: openpi stores the
    two tied, as PaliGemma trains them. A checkpoint's own embeddings always win over that copy (the fixer's
    result depends on key order). The small sizes build them untied (the head is never used, so it stays
    at its random initialisation): there a checkpoint without embeddings is missing them, not tied."""
    given = {k if k.startswith("model.") else f"model.{k}": v for k, v in state_dict.items()}
    root, quiet = logging.getLogger(), _DropPatchEmbeddingNotes()
    root.addFilter(quiet)
    try:
        state_dict = policy._fix_pytorch_state_dict_keys(state_dict, policy.config)
    finally:
        root.removeFilter(quiet)
    fixed = {k if k.startswith("model.") else f"model.{k}": v for k, v in state_dict.items()}
    if EMBED_TOKENS in given:
        fixed[EMBED_TOKENS] = given[EMBED_TOKENS]
    elif policy.config.size is not None:
        fixed.pop(EMBED_TOKENS, None)
    return fixed


@dataclass
class PaliGemmaSizes:
    """The small-size fields and properties of the pi0 and pi05 TAG configs (mixed in before ``TAGConfigMixin``)."""

    # None: the model size's value (the full size: pi0's / pi05's 224 px and 48 / 200 tokens). An explicit
    # value is kept, whatever the size.
    image_resolution: tuple[int, int] | None = None
    tokenizer_max_length: int | None = None

    # The built-in word tokenizer of the small sizes.
    tag_tiny_tokenizer: ClassVar[str]

    @property
    def size(self) -> ModelSize | None:
        """The small-model shapes, or None for LeRobot's full size."""
        return MODEL_SIZES.get(self.model_size)

    @property
    def resolved_tokenizer_name(self) -> str:
        if self.tokenizer_name:
            return self.tokenizer_name
        return PALIGEMMA_TOKENIZER if self.size is None else self.tag_tiny_tokenizer


class PaliGemmaPrefix:
    """The prefix of a 2B batch: its pad masks, the filled KV cache, and the inputs the expert also reads."""

    def __init__(self, pad_masks: Tensor, past_key_values: Any, inputs: dict[str, Tensor]):
        self.pad_masks = pad_masks
        self.past_key_values = past_key_values
        self.inputs = inputs


class PaliGemmaPrefixAdapter:
    """The TAG adapter half that pi0 and pi05 share (mixed into their model modules)."""

    def embed_images(self, images: list[Tensor]) -> list[Tensor]:
        return [self.paligemma_with_expert.embed_image(img) for img in images]

    def embed_prefix_from_image_embeddings(
        self, img_embs: list[Tensor], img_masks: list[Tensor], lang_tokens: Tensor, lang_masks: Tensor
    ) -> tuple[Tensor, Tensor, Tensor]:
        """``embed_prefix`` with the SigLIP embeddings already computed (so they can be shared or cached)."""
        embs, pad_masks = [], []
        for img_emb, img_mask in zip(img_embs, img_masks, strict=True):
            bsize, num_img_embs = img_emb.shape[:2]
            embs.append(img_emb)
            pad_masks.append(img_mask[:, None].expand(bsize, num_img_embs))
        embs.append(self.paligemma_with_expert.embed_language_tokens(lang_tokens))
        pad_masks.append(lang_masks)
        embs = torch.cat(embs, dim=1)
        pad_masks = torch.cat(pad_masks, dim=1)
        # Images and language attend to each other bidirectionally (all zeros in the att mask).
        att_masks = torch.zeros(pad_masks.shape, dtype=torch.bool, device=pad_masks.device)
        return embs, pad_masks, att_masks

    def tag_cond_prefix(self, prefix: PaliGemmaPrefix, bsize: int) -> PaliGemmaPrefix:
        parts = (prefix.pad_masks, prefix.past_key_values, prefix.inputs)
        return PaliGemmaPrefix(*(first_rows(x, bsize) for x in parts))

    def _prefix_forward(
        self, img_embs, img_masks, inputs: dict[str, Tensor]
    ) -> tuple[Tensor, Tensor, Any, dict[str, Tensor]]:
        """The prefix run once through the VLM, as the sampler runs it: the VLM's output hidden states
        (B, prefix, width), the pad masks, the KV cache, and the inputs left for the expert (pi0's state).
        ``inputs`` holds ``tokens`` and ``masks`` (and, for pi0, ``state``)."""
        inputs = dict(inputs)
        prefix_embs, pad_masks, att_masks = self.embed_prefix_from_image_embeddings(
            img_embs, img_masks, inputs.pop("tokens"), inputs.pop("masks")
        )
        att_4d = prepare_attention_masks_4d(make_att_2d_masks(pad_masks, att_masks))
        position_ids = torch.cumsum(pad_masks, dim=1) - 1
        self.paligemma_with_expert.paligemma.model.language_model.config._attn_implementation = "eager"  # noqa: SLF001
        (prefix_out, _), past_key_values = self.paligemma_with_expert.forward(
            attention_mask=att_4d,
            position_ids=position_ids,
            past_key_values=None,
            inputs_embeds=[prefix_embs, None],
            use_cache=True,
        )
        return prefix_out, pad_masks, past_key_values, inputs

    def tag_prefix_cache(self, img_embs, img_masks, inputs: dict[str, Tensor]) -> PaliGemmaPrefix:
        """``inputs`` holds ``tokens`` and ``masks`` (and, for pi0, ``state``, which the expert reads)."""
        _, pad_masks, past_key_values, rest = self._prefix_forward(img_embs, img_masks, inputs)
        return PaliGemmaPrefix(pad_masks, past_key_values, rest)

    def tag_prefix_hidden(self, img_embs, img_masks, inputs: dict[str, Tensor]) -> Tensor:
        return self._prefix_forward(img_embs, img_masks, inputs)[0]

    def tag_vlm(self) -> nn.Module:
        return self.paligemma_with_expert.paligemma
