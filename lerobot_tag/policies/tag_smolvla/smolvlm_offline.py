"""SmolVLM2-500M-Video-Instruct's shapes, written here for offline full-size ``tag_smolvla`` runs.

LeRobot's SmolVLA builds its VLM from ``AutoConfig.from_pretrained("HuggingFaceTB/SmolVLM2-500M-Video-
Instruct")`` and reads two token ids from that repo's processor, even with ``load_vlm_weights=False``
(``smolvla/smolvlm_with_expert.py``). With ``--policy.vlm_model_name=`` :data:`OFFLINE_SMOLVLM_NAME`
these two calls are answered by the config below and a word tokenizer of the same vocabulary size
(:mod:`.smolvlm_config`), so the full-size model (random weights: nothing pretrained can be loaded
offline) builds with LeRobot's own classes at its real sizes. The hub id stays the default; this name
is used only when asked for.

Where each number comes from. This session had no network, so none of them was read from the hub's
``config.json``; the ones marked *unverified* are the published numbers as recalled (the model card:
SmolLM2-360M as the text model, SigLIP base patch-16/512 as the vision encoder; SmolVLA's paper: 64
visual tokens per frame, half the VLM's layers kept), cross-checked only against each other and
against what LeRobot's SmolVLA defaults imply. Check them against the hub where it can be reached:
``AutoConfig.from_pretrained("HuggingFaceTB/SmolVLM2-500M-Video-Instruct")``.
"""

from __future__ import annotations

OFFLINE_SMOLVLM_NAME = "lerobot_tag/offline-SmolVLM2-500M-Video-Instruct"

# SmolLM2's 49152 words plus SmolVLM's image tokens (row/column markers, <global-img>, <image>, ...):
# unverified.
SMOLVLM2_500M_VOCABULARY_SIZE = 49280

# The text model, SmolLM2-360M's shape (unverified: published numbers as recalled). Consistent with LeRobot:
# SmolVLA's expert is ``expert_width_multiplier`` 0.75 x 960 = 720 wide, its default ``num_vlm_layers=16``
# keeps half of the 32 layers, and the whole policy comes to about 450M parameters, SmolVLA's published size.
TEXT_CONFIG: dict = {
    "model_type": "llama",  # transformers' SmolVLMConfig default text model
    "hidden_size": 960,  # unverified
    "intermediate_size": 2560,  # unverified
    "num_hidden_layers": 32,  # unverified (LeRobot cuts it to num_vlm_layers, 16 by default)
    "num_attention_heads": 15,  # unverified
    "num_key_value_heads": 5,  # unverified
    "head_dim": 64,  # 960 / 15
    "vocab_size": SMOLVLM2_500M_VOCABULARY_SIZE,
    "rms_norm_eps": 1e-5,  # transformers' SmolVLMConfig default text config (rms_norm_eps=1e-5)
    "hidden_act": "silu",  # transformers' LlamaConfig default
    "max_position_embeddings": 8192,  # unverified; LeRobot's SmolVLA computes its own RoPE (apply_rope)
    # unverified (100000 as recalled); unused: LeRobot's apply_rope has its own max_wavelength=10_000
    "rope_parameters": {"rope_type": "default", "rope_theta": 100000.0},
    "tie_word_embeddings": False,
    "pad_token_id": 2,  # unverified; the stand-in tokenizer's pad id is used instead (smolvlm_config)
}

# The vision encoder, SigLIP base patch-16 at 512 px (unverified: published numbers as recalled). Consistent
# with LeRobot: SmolVLA's ``resize_imgs_with_padding`` default is (512, 512).
VISION_CONFIG: dict = {
    "hidden_size": 768,  # unverified
    "num_attention_heads": 12,  # unverified
    "patch_size": 16,  # unverified
    "image_size": 512,  # unverified; LeRobot's resize_imgs_with_padding default (512, 512)
    # transformers' SmolVLMVisionConfig defaults, which (as recalled, unverified) the hub config leaves unset:
    "num_hidden_layers": 12,
    "intermediate_size": 3072,
    "hidden_act": "gelu_pytorch_tanh",
    "layer_norm_eps": 1e-6,
}

# Pixel shuffle: 512 / 16 = 32 patches a side, shuffled by 4 into 8 x 8 = 64 tokens per camera, SmolVLA's
# published 64 visual tokens per frame (unverified: recalled; transformers' SmolVLMConfig default is 2).
SCALE_FACTOR = 4

# ``<image>``'s id in SmolVLM2's tokenizer is 49190 (unverified, recalled). SmolVLA never looks it up (it
# embeds images through the vision model and connector directly), so the stand-in's own id is used.
IMAGE_TOKEN_ID_ON_THE_HUB = 49190


def smolvlm2_500m_config(pad_token_id: int, image_token_id: int):
    """A ``SmolVLMConfig`` of SmolVLM2-500M-Video-Instruct's shapes (see above for each number's source)."""
    from transformers import SmolVLMConfig

    text = {**TEXT_CONFIG, "pad_token_id": pad_token_id}
    return SmolVLMConfig(
        text_config=text,
        vision_config=dict(VISION_CONFIG),
        scale_factor=SCALE_FACTOR,
        image_token_id=image_token_id,
        pad_token_id=pad_token_id,
        tie_word_embeddings=False,
        vocab_size=SMOLVLM2_500M_VOCABULARY_SIZE,
    )
