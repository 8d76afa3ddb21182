"""Guided and plain inference with the Python API (tiny size: runs offline on a CPU).

    HF_HUB_OFFLINE=1 python examples/guided_inference.py

For a real checkpoint use ``TAGPI0Policy.from_pretrained(path)`` and
``make_pre_post_processors(policy.config, pretrained_path=path)`` instead of building from scratch.
"""

import torch

from lerobot.configs import FeatureType, PolicyFeature

from lerobot_tag import naming
from lerobot_tag.policies.tag_pi0 import TAGPI0Config, make_tag_pi0_pre_post_processors
from lerobot_tag.policies.tag_pi0.modeling_tag_pi0 import TAGPI0Policy

front, wrist = "observation.images.front", "observation.images.wrist"
image = PolicyFeature(FeatureType.VISUAL, (3, 64, 64))
config = TAGPI0Config(
    model_size="tiny",
    device="cpu",
    guidance_scale=1.25,
    uncond_mode="background",
    input_features={front: image, wrist: image, "observation.state": PolicyFeature(FeatureType.STATE, (4,))},
    output_features={"action": PolicyFeature(FeatureType.ACTION, (4,))},
)
policy = TAGPI0Policy(config)
preprocess, postprocess = make_tag_pi0_pre_post_processors(config)

observation = {
    front: torch.rand(1, 3, 64, 64),
    wrist: torch.rand(1, 3, 64, 64),
    naming.background_key(front): torch.rand(1, 3, 64, 64),  # what --env.background=true provides
    "observation.state": torch.zeros(1, 4),
    "task": "go to the red block",
}
batch = preprocess(observation)
noise = torch.randn(1, config.chunk_size, config.max_action_dim)
guided = postprocess(policy.predict_action_chunk(batch, noise=noise))
print("guided chunk", tuple(guided.shape), "residual norm per step:", policy.guidance_residual_norms[:, 0])
config.guidance_scale = 1.0  # plain pi0: the uncond branch is skipped
plain = postprocess(policy.predict_action_chunk(batch, noise=noise))
print("max |guided - plain| =", float((guided - plain).abs().max()))
