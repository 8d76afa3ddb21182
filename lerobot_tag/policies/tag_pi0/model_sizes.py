"""Model sizes for tag_pi0: LeRobot's full pi0, and small sizes that run on a CPU.

LeRobot's ``PaliGemmaWithExpertModel`` hard-codes the PaliGemma 2B shapes (257k vocabulary, SigLIP
So400m, a 2048-wide projector) and its joint attention assumes 8 heads. A small size keeps every
class and code path of LeRobot's pi0 and only changes widths, depths, the vision tower, the
vocabulary and the image resolution; ``modeling_tag_pi0`` builds the modules from these numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.policies.pi0.modeling_pi0 import GemmaConfig

# LeRobot's joint attention reshapes to ``1 * 8 * head_dim`` (compute_layer_complete).
PI0_JOINT_ATTENTION_HEADS = 8
FULL = "full"


@dataclass(frozen=True)
class VisionSize:
    hidden_size: int
    num_hidden_layers: int
    num_attention_heads: int
    intermediate_size: int
    patch_size: int


@dataclass(frozen=True)
class ModelSize:
    """Every shape a small pi0 needs; ``vocab_size`` comes from its locally built tokenizer."""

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

KNOWN_MODEL_SIZES = (FULL, *MODEL_SIZES)
