"""A tiny random-weight tag_pi0 checkpoint for tag_libero's cameras, state and action."""

from __future__ import annotations

from pathlib import Path

import torch

from lerobot.configs import FeatureType, PolicyFeature

from lerobot_tag.policies.tag_pi0.configuration_tag_pi0 import TAGPI0Config
from lerobot_tag.policies.tag_pi0.modeling_tag_pi0 import TAGPI0Policy
from lerobot_tag.policies.tag_pi0.processor_tag_pi0 import make_tag_pi0_pre_post_processors

STATE_DIM, ACTION_DIM = 8, 7  # LiberoProcessorStep's state: eef pos, axis-angle, gripper qpos
CHUNK = 4


def tiny_config(image_size: int, **overrides) -> TAGPI0Config:
    img = PolicyFeature(FeatureType.VISUAL, (3, image_size, image_size))
    kwargs = dict(
        model_size="tiny",
        device="cpu",
        chunk_size=CHUNK,
        n_action_steps=CHUNK,
        input_features={
            "observation.images.image": img,
            "observation.images.image2": img,
            "observation.state": PolicyFeature(FeatureType.STATE, (STATE_DIM,)),
        },
        output_features={"action": PolicyFeature(FeatureType.ACTION, (ACTION_DIM,))},
    )
    return TAGPI0Config(**(kwargs | overrides))


def tiny_policy_and_processors(image_size: int, seed: int = 0, **overrides):
    """``(policy, preprocessor, postprocessor)`` with random weights (no dataset stats: identity normalization)."""
    torch.manual_seed(seed)
    config = tiny_config(image_size, **overrides)
    return (TAGPI0Policy(config).eval(), *make_tag_pi0_pre_post_processors(config))


def write_tiny_checkpoint(path: Path, image_size: int, seed: int = 0) -> Path:
    """Policy and processors as ``lerobot-eval --policy.path`` loads them."""
    for part in tiny_policy_and_processors(image_size, seed):
        part.save_pretrained(path)
    return path
