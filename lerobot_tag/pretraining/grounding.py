"""The grounding task on a TAG policy's own VLM: per-patch logits of the named object, from the image tokens.

A row is a front image (with the wrist camera and the state, as the policy's prefix holds them) and an
instruction naming one block of the scene. The raw row goes through the policy type's own preprocessor
(tokenizer, normalizer; pi05 writes the state into the prompt), the images through the policy's
``_tag_preprocess_images`` and its model's ``embed_images``, and the prefix, images and language, through
the VLM by the model's ``tag_prefix_hidden``: exactly the prefix the guided sampler runs (pi0 / pi05:
``paligemma_with_expert.forward(inputs_embeds=[prefix_embs, None])``, SmolVLA: ``vlm_with_expert.forward``).
The VLM's output hidden states at the front camera's image tokens (where the policy's attention layout puts
them) go through :class:`GroundingHead`, one logit per patch. The action expert is not on this path.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor, nn

from lerobot.utils.constants import OBS_STATE

from ..attention.share import covered_patches
from .scenes import SceneSet

FRONT, WRIST = "observation.images.front", "observation.images.wrist"


def tag_clutter_features(image_size: int) -> tuple[dict, dict]:
    """The input and output features a policy built from the tag_clutter env gets (LeRobot's own mapping)."""
    from lerobot.configs import FeatureType
    from lerobot.envs.utils import env_to_policy_features

    from ..envs.configs import TagClutterEnvConfig

    features = env_to_policy_features(TagClutterEnvConfig(task="reach", image_size=image_size))
    outputs = {k: f for k, f in features.items() if f.type is FeatureType.ACTION}
    return {k: f for k, f in features.items() if k not in outputs}, outputs


def build_policy(policy_type: str, image_size: int, init_seed: int):
    """A tiny TAG policy of ``policy_type`` for tag_clutter, initialised by LeRobot's own constructor."""
    from .. import registry

    inputs, outputs = tag_clutter_features(image_size)
    config = registry.get(policy_type).config_cls(
        model_size="tiny", device="cpu", push_to_hub=False, input_features=inputs, output_features=outputs
    )
    torch.manual_seed(init_seed)
    return registry.get(policy_type).policy_cls(config)


def vlm_module(policy) -> nn.Module:
    """The policy's VLM (vision tower, projector or connector, text model): what the pretraining trains (the
    adapter's ``tag_vlm``)."""
    return policy.model.tag_vlm()


def vlm_width(policy) -> int:
    return vlm_module(policy).config.text_config.hidden_size


class GroundingHead(nn.Module):
    """One logit per image token: a linear map of the VLM's output hidden state (dropped after pretraining)."""

    def __init__(self, width: int, prior: float = 0.1):
        super().__init__()
        self.proj = nn.Linear(width, 1)
        with torch.no_grad():  # start at the labels' base rate (about 1.5 of 16 patches)
            self.proj.bias.fill_(float(np.log(prior / (1 - prior))))

    def forward(self, hidden: Tensor) -> Tensor:
        return self.proj(hidden).squeeze(-1)


def raw_rows(scenes: SceneSet, scene_index: np.ndarray, object_index: np.ndarray) -> dict:
    """The raw policy input of each row (scene, named object), as ``preprocess_observation`` makes it from the env."""

    def images(pixels: np.ndarray) -> Tensor:
        return torch.from_numpy(pixels[scene_index]).permute(0, 3, 1, 2).contiguous().float() / 255

    return {
        FRONT: images(scenes.front),
        WRIST: images(scenes.wrist),
        OBS_STATE: torch.from_numpy(scenes.state[scene_index]),
        "task": [str(t) for t in scenes.instructions[scene_index, object_index]],
    }


def patch_grid(policy, batch: dict) -> tuple[tuple[int, int], slice]:
    """The front camera's patch grid and its image tokens' positions in the prefix (the attention layout's)."""
    keys = policy.tag_attention_layout().keys(policy, batch)
    return keys.grid, keys.cameras[FRONT]


def patch_labels(policy, scenes: SceneSet, grid: tuple[int, int]) -> Tensor:
    """(N, MAX_OBJECTS, patches) bool: the patches each object covers, its mask as the model sees the image."""
    layout = policy.tag_attention_layout()
    masks = torch.from_numpy(scenes.object_masks())
    n, k, h, w = masks.shape
    framed = layout.to_model_frame(policy, masks.reshape(n * k, h, w))
    return covered_patches(framed, grid).reshape(n, k, -1)


def grounding_logits(policy, head: GroundingHead, batch: dict, rows_per_image: int = 1) -> Tensor:
    """(B, patches) logits for a preprocessed batch. Rows come in groups of ``rows_per_image`` that share their
    cameras (one scene, several instructions): each group's images are embedded once and shared, as the guided
    sampler shares an unguided camera's embedding between its branches (the same tensors)."""
    images, img_masks = policy._tag_preprocess_images(batch)
    inputs = policy._tag_prefix_inputs(batch)
    embs = policy.model.embed_images([img[::rows_per_image] for img in images])
    embs = [e.repeat_interleave(rows_per_image, dim=0) for e in embs]
    hidden = policy.model.tag_prefix_hidden(embs, img_masks, inputs)
    _, tokens = patch_grid(policy, batch)
    return head(hidden[:, tokens].float())
