"""Tiny tag_pi0 models, batches and the two-pass reference used by the policy tests."""

from __future__ import annotations

from pathlib import Path

import torch
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.policies.pi0.configuration_pi0 import PI0Config
from safetensors.torch import save_file

from lerobot_tag import naming
from lerobot_tag.policies.tag_pi0.configuration_tag_pi0 import TAGPI0Config
from lerobot_tag.policies.tag_pi0.modeling_tag_pi0 import TAGPI0Policy
from lerobot_tag.policies.tag_pi0.processor_tag_pi0 import make_tag_pi0_pre_post_processors

FRONT, WRIST = "observation.images.front", "observation.images.wrist"
RES = 64
STATE_DIM = ACTION_DIM = 4
CHUNK = 8


def features(streams=(naming.Stream.ERASED, naming.Stream.BACKGROUND, naming.Stream.TARGET_MASK)):
    visual = PolicyFeature(FeatureType.VISUAL, (3, RES, RES))
    feats = {FRONT: visual, WRIST: visual}
    feats.update({naming.stream_key(FRONT, s): visual for s in streams})
    feats["observation.state"] = PolicyFeature(FeatureType.STATE, (STATE_DIM,))
    return feats


def make_config(**overrides) -> TAGPI0Config:
    kwargs = dict(
        model_size="tiny",
        device="cpu",
        chunk_size=CHUNK,
        n_action_steps=CHUNK,
        input_features=features(),
        output_features={"action": PolicyFeature(FeatureType.ACTION, (ACTION_DIM,))},
    )
    kwargs.update(overrides)
    return TAGPI0Config(**kwargs)


def write_pi0_checkpoint(policy, path: Path, openpi_keys: bool = False):
    """A checkpoint as LeRobot's pi0 writes it: a ``pi0`` config and pi0's parameter names."""
    c = policy.config
    PI0Config(device="cpu", chunk_size=c.chunk_size, n_action_steps=c.n_action_steps)._save_pretrained(path)
    state = {k: v.clone().contiguous() for k, v in policy.state_dict().items()}
    if openpi_keys:
        # openpi conversions: no "model." prefix, older MLP names, no (unused) language-model heads
        state = {
            k.removeprefix("model.").replace("action_time_mlp_", "time_mlp_"): v
            for k, v in state.items()
            if "lm_head" not in k
        }
    save_file(state, str(path / "model.safetensors"))


def make_policy(seed: int = 0, **overrides) -> TAGPI0Policy:
    torch.manual_seed(seed)
    return TAGPI0Policy(make_config(**overrides)).eval()


def raw_observation(batch_size: int = 2, seed: int = 0) -> dict:
    """An env-like observation: cameras and streams in [0, 1], a target mask, state and task."""
    g = torch.Generator().manual_seed(seed)
    obs = {k: torch.rand(batch_size, 3, RES, RES, generator=g) for k in (FRONT, WRIST)}
    obs[naming.erased_key(FRONT)] = torch.rand(batch_size, 3, RES, RES, generator=g)
    obs[naming.background_key(FRONT)] = torch.rand(batch_size, 3, RES, RES, generator=g)
    mask = torch.zeros(batch_size, 3, RES, RES)
    mask[:, :, 10:30, 20:40] = 1.0
    obs[naming.target_mask_key(FRONT)] = mask
    obs["observation.state"] = torch.rand(batch_size, STATE_DIM, generator=g)
    obs["task"] = ["go to the red block"] * batch_size
    return obs


def preprocess(policy: TAGPI0Policy, obs: dict) -> dict:
    pre, _ = make_tag_pi0_pre_post_processors(policy.config)
    return pre(dict(obs))


def expected_uncond_front(batch: dict, mode: str) -> torch.Tensor:
    """The paper's uncond image for each mode, written independently of the package."""
    front = batch[FRONT]
    mask = batch[naming.target_mask_key(FRONT)] > 0.5
    return {
        "background": lambda: batch[naming.background_key(FRONT)],
        "black": lambda: torch.zeros_like(front),
        "erase": lambda: batch[naming.erased_key(FRONT)],
        "gray_mask": lambda: torch.where(mask, torch.full_like(front, 0.5), front),
        "black_mask": lambda: torch.where(mask, torch.zeros_like(front), front),
    }[mode]()


def noise_for(policy, batch_size: int, seed: int = 1) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    cfg = policy.config
    return torch.randn(batch_size, cfg.chunk_size, cfg.max_action_dim, generator=g)


class SiglipCalls:
    """Counts images embedded by the vision tower (batch rows, summed over calls)."""

    def __init__(self, policy):
        self.rows = 0
        self.calls = 0
        tower = policy.model.paligemma_with_expert.paligemma.model.vision_tower
        self._handle = tower.register_forward_hook(self._hook)

    def _hook(self, module, args, output):
        self.calls += 1
        self.rows += args[0].shape[0]

    def reset(self):
        self.rows = self.calls = 0
