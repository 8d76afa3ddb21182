"""The small SmolVLM of ``tag_smolvla``, built in code so that it needs nothing from the hub.

LeRobot's ``SmolVLMWithExpertModel.__init__`` asks the hub for two things even when it trains from
scratch (``load_vlm_weights=False``): ``AutoConfig.from_pretrained(model_id)`` for the VLM shapes and
``AutoProcessor.from_pretrained(model_id)``, of which ``VLAFlowMatching`` reads only two token ids
(``processor.tokenizer.fake_image_token_id`` and ``global_image_token_id``). A small size answers
exactly these two calls, for its own model id only, with a :class:`~transformers.SmolVLMConfig` of
the sizes below and the policy's locally built word tokenizer; everything else (the VLM, the action
expert, the cross-attention projections, which parameters train) is LeRobot's own construction.

The full size asks the hub, unless ``vlm_model_name`` is :data:`~.smolvlm_offline.OFFLINE_SMOLVLM_NAME`:
then the same two calls are answered with SmolVLM2-500M's shapes (:mod:`.smolvlm_offline`, random
weights) and a word tokenizer of its vocabulary size registered under that name, which the processors
resolve too (an offline full-size build; :func:`offline_smolvlm` does the same for LeRobot's own
``SmolVLAPolicy``).
"""

from __future__ import annotations

import copy
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from ..common.tokenizer import TINY_VOCABULARY, load_tokenizer, register_word_tokenizer
from .smolvlm_offline import OFFLINE_SMOLVLM_NAME, SMOLVLM2_500M_VOCABULARY_SIZE, smolvlm2_500m_config

# SmolVLM's image markers, as its tokenizer spells them (``<image>`` is the config's image token).
FAKE_IMAGE_TOKEN = "<fake_token_around_image>"
GLOBAL_IMAGE_TOKEN = "<global-img>"
IMAGE_TOKEN = "<image>"
SMOLVLM_IMAGE_TOKENS: tuple[str, ...] = (FAKE_IMAGE_TOKEN, GLOBAL_IMAGE_TOKEN, IMAGE_TOKEN)

# The model id a small size gives LeRobot's constructor (it names no hub repo) and its tokenizer.
TINY_SMOLVLM_NAME = "lerobot_tag/tiny-smolvlm"
TINY_SMOLVLA_TOKENIZER_NAME = "lerobot_tag/tiny-word-tokenizer-smolvla"
register_word_tokenizer(TINY_SMOLVLA_TOKENIZER_NAME, TINY_VOCABULARY, SMOLVLM_IMAGE_TOKENS)
# The stand-in of SmolVLM2-500M's tokenizer (its vocabulary size, the image markers), under the offline VLM's
# name: a full-size config with that vlm_model_name tokenizes with it (resolved_tokenizer_name).
register_word_tokenizer(
    OFFLINE_SMOLVLM_NAME, TINY_VOCABULARY, SMOLVLM_IMAGE_TOKENS, vocab_size=SMOLVLM2_500M_VOCABULARY_SIZE
)


@dataclass(frozen=True)
class SmolVLMSize:
    """The shapes of a small SmolVLM (a LLaMA text model, a SigLIP-style vision tower, a pixel-shuffle
    connector). The text depth is the policy's ``num_vlm_layers``; the vocabulary is its tokenizer's."""

    text_width: int
    text_mlp_dim: int
    text_heads: int
    text_kv_heads: int
    text_head_dim: int
    vision_width: int
    vision_mlp_dim: int
    vision_depth: int
    vision_heads: int
    patch_size: int
    scale_factor: int  # pixel shuffle: (image / patch / scale)^2 tokens per camera
    # The policy defaults of this size (applied when the field still has SmolVLA's default).
    num_vlm_layers: int
    image_size: int
    tokenizer_max_length: int

    def __post_init__(self):
        if self.text_heads * self.text_head_dim != self.text_width or self.text_heads % self.text_kv_heads:
            raise ValueError("text heads * head_dim must equal the width, and heads be a multiple of kv heads")
        if self.vision_width % self.vision_heads:
            raise ValueError("the vision width must be a multiple of the vision heads")

    def check_image_size(self, resize: tuple[int, int] | None, model_size: str) -> int:
        """The square side the vision tower is built for, or a ValueError naming the fix."""
        if resize is None or resize[0] != resize[1]:
            raise ValueError(
                f"model_size={model_size} builds its vision tower for square images; set "
                f"--policy.resize_imgs_with_padding='[{self.image_size}, {self.image_size}]' (got {resize})."
            )
        side = resize[0]
        unit = self.patch_size * self.scale_factor
        if side % unit:
            raise ValueError(
                f"resize_imgs_with_padding={tuple(resize)} must be a multiple of {unit} (patch "
                f"{self.patch_size} times pixel-shuffle scale {self.scale_factor}) for model_size={model_size}."
            )
        return side


MODEL_SIZES: dict[str, SmolVLMSize] = {
    # ~3M parameters: 64 px images, patch 8 and pixel shuffle 2 (16 tokens per camera), 4 text layers
    # (self-attention and cross-attention alternate, as in SmolVLA), a 144-wide action expert.
    "tiny": SmolVLMSize(
        text_width=192,
        text_mlp_dim=512,
        text_heads=6,
        text_kv_heads=2,
        text_head_dim=32,
        vision_width=96,
        vision_mlp_dim=256,
        vision_depth=2,
        vision_heads=4,
        patch_size=8,
        scale_factor=2,
        num_vlm_layers=4,
        image_size=64,
        tokenizer_max_length=16,
    ),
}


def image_token_ids(tokenizer) -> dict[str, int | None]:
    """The ids of SmolVLM's image markers in ``tokenizer`` (None where it lacks one)."""
    ids = {}
    markers = (("fake_image", FAKE_IMAGE_TOKEN), ("global_image", GLOBAL_IMAGE_TOKEN), ("image", IMAGE_TOKEN))
    for name, token in markers:
        known = getattr(tokenizer, f"{name}_token_id", None)  # a real SmolVLM tokenizer names them
        if known is None:
            tid = tokenizer.convert_tokens_to_ids(token)
            known = None if tid is None or tid == tokenizer.unk_token_id else tid
        ids[name] = known
    return ids


class SmolVLMTokenizerView:
    """A tokenizer with SmolVLM's named image-marker ids (``fake_image_token_id``, ...), which a word
    tokenizer only knows as special tokens. Everything else is the wrapped tokenizer's."""

    def __init__(self, tokenizer):
        self._tokenizer = tokenizer
        ids = image_token_ids(tokenizer)
        self.fake_image_token_id = ids["fake_image"]
        self.global_image_token_id = ids["global_image"]
        self.image_token_id = ids["image"]

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):  # copy / pickle probe private names before __dict__ is filled
            raise AttributeError(name)
        return getattr(self._tokenizer, name)

    def __len__(self) -> int:
        return len(self._tokenizer)


class LocalSmolVLMProcessor:
    """What ``SmolVLMWithExpertModel`` keeps of SmolVLM's processor: its tokenizer."""

    def __init__(self, tokenizer):
        self.tokenizer = SmolVLMTokenizerView(tokenizer)


def build_smolvlm_config(size: SmolVLMSize, tokenizer, num_vlm_layers: int, image_size: int):
    """A ``SmolVLMConfig`` of ``size`` whose vocabulary is ``tokenizer``'s."""
    from transformers import SmolVLMConfig

    vocab_size = len(tokenizer)
    pad_id = tokenizer.pad_token_id if tokenizer.pad_token_id is not None else 0
    image_id = image_token_ids(tokenizer)["image"]
    return SmolVLMConfig(
        text_config={
            "model_type": "llama",
            "hidden_size": size.text_width,
            "intermediate_size": size.text_mlp_dim,
            "num_hidden_layers": num_vlm_layers if num_vlm_layers > 0 else size.num_vlm_layers,
            "num_attention_heads": size.text_heads,
            "num_key_value_heads": size.text_kv_heads,
            "head_dim": size.text_head_dim,
            "vocab_size": vocab_size,
            "rms_norm_eps": 1e-5,
            "pad_token_id": pad_id,
            "tie_word_embeddings": False,
            "max_position_embeddings": 1024,
        },
        vision_config={
            "hidden_size": size.vision_width,
            "intermediate_size": size.vision_mlp_dim,
            "num_hidden_layers": size.vision_depth,
            "num_attention_heads": size.vision_heads,
            "image_size": image_size,
            "patch_size": size.patch_size,
        },
        scale_factor=size.scale_factor,
        image_token_id=image_id if image_id is not None else vocab_size,
        pad_token_id=pad_id,
        tie_word_embeddings=False,
        vocab_size=vocab_size,
    )


_HUB_ANSWER_LOCK = threading.RLock()


@contextmanager
def answer_smolvlm_hub_calls(model_id: str, vlm_config, processor) -> Iterator[None]:
    """While it is open, ``SmolVLMWithExpertModel`` gets ``vlm_config`` and ``processor`` for ``model_id``
    instead of asking the hub; any other model id still goes to transformers' own ``Auto*`` classes."""
    from lerobot.policies.smolvla import smolvlm_with_expert as swe

    with _HUB_ANSWER_LOCK:
        real_config, real_processor = swe.AutoConfig, swe.AutoProcessor

        class LocalAutoConfig:
            @staticmethod
            def from_pretrained(name, *args, **kwargs):
                if name == model_id:
                    return copy.deepcopy(vlm_config)
                return real_config.from_pretrained(name, *args, **kwargs)

        class LocalAutoProcessor:
            @staticmethod
            def from_pretrained(name, *args, **kwargs):
                if name == model_id:
                    return processor
                return real_processor.from_pretrained(name, *args, **kwargs)

        swe.AutoConfig, swe.AutoProcessor = LocalAutoConfig, LocalAutoProcessor
        try:
            yield
        finally:
            swe.AutoConfig, swe.AutoProcessor = real_config, real_processor


def offline_smolvlm_config(tokenizer):
    """SmolVLM2-500M-Video-Instruct's ``SmolVLMConfig`` (:mod:`.smolvlm_offline`) with ``tokenizer``'s ids."""
    if len(tokenizer) != SMOLVLM2_500M_VOCABULARY_SIZE:
        raise ValueError(
            f"the offline SmolVLM2-500M has {SMOLVLM2_500M_VOCABULARY_SIZE} token embeddings; the tokenizer has "
            f"{len(tokenizer)} ids (leave --policy.tokenizer_name unset for its stand-in)."
        )
    image_id = image_token_ids(tokenizer)["image"]
    pad_id = tokenizer.pad_token_id if tokenizer.pad_token_id is not None else 0
    return smolvlm2_500m_config(pad_token_id=pad_id, image_token_id=image_id if image_id is not None else 0)


@contextmanager
def offline_smolvlm(tokenizer_name: str = OFFLINE_SMOLVLM_NAME) -> Iterator[None]:
    """While it is open, :data:`OFFLINE_SMOLVLM_NAME` builds SmolVLM2-500M's shapes with random weights in
    any ``SmolVLMWithExpertModel`` (LeRobot's own ``SmolVLAPolicy`` too), tokenized by ``tokenizer_name``."""
    tokenizer = load_tokenizer(tokenizer_name)
    processor = LocalSmolVLMProcessor(tokenizer)
    with answer_smolvlm_hub_calls(OFFLINE_SMOLVLM_NAME, offline_smolvlm_config(tokenizer), processor):
        yield


@contextmanager
def local_smolvlm(config) -> Iterator[None]:
    """Answer the hub calls of a small ``tag_smolvla`` config's VLM, and of a full-size one whose
    ``vlm_model_name`` is the offline SmolVLM2-500M; a no-op for any other full-size config."""
    size = MODEL_SIZES.get(config.model_size)
    if size is None:
        if config.vlm_model_name != OFFLINE_SMOLVLM_NAME:
            yield
            return
        if config.load_vlm_weights:
            raise ValueError(
                f"vlm_model_name={OFFLINE_SMOLVLM_NAME!r} builds SmolVLM2-500M's shapes with random weights for "
                "offline runs: there are no weights to load (load_vlm_weights=True). Use the hub's "
                "'HuggingFaceTB/SmolVLM2-500M-Video-Instruct' to load them."
            )
        with offline_smolvlm(config.resolved_tokenizer_name):
            yield
        return
    tokenizer = load_tokenizer(config.resolved_tokenizer_name)
    image_size = size.check_image_size(config.resize_imgs_with_padding, config.model_size)
    vlm_config = build_smolvlm_config(size, tokenizer, config.num_vlm_layers, image_size)
    with answer_smolvlm_hub_calls(config.vlm_model_name, vlm_config, LocalSmolVLMProcessor(tokenizer)):
        yield
