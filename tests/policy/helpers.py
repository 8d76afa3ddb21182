"""Tiny TAG models of every policy type, batches and the two-pass references used by the policy tests.

A :class:`Kit` bundles what differs per type (classes, processors, reference, vision tower); tests
that hold for every TAG policy take the ``kit`` fixture (conftest.py) and run once per type.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch
from safetensors.torch import save_file

from lerobot.configs import FeatureType, PolicyFeature

from lerobot_tag import naming, registry

FRONT, WRIST = "observation.images.front", "observation.images.wrist"
RES = 64
STATE_DIM = ACTION_DIM = 4
CHUNK = 8


@dataclass(frozen=True)
class Kit:
    """What one TAG policy type brings to the shared tests, read from its registry entry."""

    type: str
    config_cls: type
    policy_cls: type
    base_config_cls: type
    base_policy_cls: type  # LeRobot's policy
    make_processors: Callable
    two_pass: Callable  # (policy, cond_batch, uncond_batch, w, noise) -> (actions, norms)
    vision_tower: Callable  # policy -> the module that embeds one camera image
    convert_module: str
    plain_chunk: Callable  # (policy, batch, noise, **rtc) -> the base policy's own chunk

    @classmethod
    def of(cls, tag_type: registry.TAGType) -> Kit:
        ref = tag_type.reference
        return cls(
            tag_type.name,
            tag_type.config_cls,
            tag_type.policy_cls,
            tag_type.base_config_cls,
            tag_type.base_policy_cls,
            tag_type.make_processors,
            ref.two_pass_tag,
            ref.vision_tower,
            tag_type.convert_module,
            ref.plain_chunk,
        )


KITS = {name: Kit.of(registry.get(name)) for name in registry.BUILTIN}
PI0, PI05, SMOLVLA = KITS["tag_pi0"], KITS["tag_pi05"], KITS["tag_smolvla"]
PALIGEMMA_KITS = (PI0, PI05)
# Every kit a test may name (the built-in types and the test's own fourth adapter, added by conftest.py).
ALL_KITS: dict[str, Kit] = dict(KITS)


def features(streams=(naming.Stream.ERASED, naming.Stream.BACKGROUND, naming.Stream.TARGET_MASK)):
    visual = PolicyFeature(FeatureType.VISUAL, (3, RES, RES))
    feats = {FRONT: visual, WRIST: visual}
    feats.update({naming.stream_key(FRONT, s): visual for s in streams})
    feats["observation.state"] = PolicyFeature(FeatureType.STATE, (STATE_DIM,))
    return feats


def make_config(kit: Kit = PI0, **overrides):
    kwargs = dict(
        model_size="tiny",
        device="cpu",
        chunk_size=CHUNK,
        n_action_steps=CHUNK,
        input_features=features(),
        output_features={"action": PolicyFeature(FeatureType.ACTION, (ACTION_DIM,))},
    )
    kwargs.update(overrides)
    return kit.config_cls(**kwargs)


def write_base_checkpoint(policy, path: Path, kit: Kit = PI0, openpi_keys: bool = False):
    """A checkpoint as the LeRobot base policy writes it: its config type and its parameter names."""
    c = policy.config
    kit.base_config_cls(device="cpu", chunk_size=c.chunk_size, n_action_steps=c.n_action_steps)._save_pretrained(path)
    state = {k: v.clone().contiguous() for k, v in policy.state_dict().items()}
    if openpi_keys:
        # openpi conversions: no "model." prefix, the other MLP names (each base's key fixer maps them
        # back), no (unused) language-model heads
        ours, theirs = ("action_time_mlp_", "time_mlp_") if kit is PI0 else ("time_mlp_", "action_time_mlp_")
        state = {k.removeprefix("model.").replace(ours, theirs): v for k, v in state.items() if "lm_head" not in k}
    save_file(state, str(path / "model.safetensors"))


def write_pi0_checkpoint(policy, path: Path, openpi_keys: bool = False):
    write_base_checkpoint(policy, path, PI0, openpi_keys)


def make_policy(seed: int = 0, kit: Kit = PI0, **overrides):
    torch.manual_seed(seed)
    return kit.policy_cls(make_config(kit, **overrides)).eval()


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


def preprocess(policy, obs: dict) -> dict:
    pre, _ = make_pre_post_processors_for(policy)
    return pre(dict(obs))


def make_pre_post_processors_for(policy):
    return ALL_KITS[policy.name].make_processors(policy.config)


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
        tower = ALL_KITS[policy.name].vision_tower(policy)
        self._handle = tower.register_forward_hook(self._hook, with_kwargs=True)

    def _hook(self, module, args, kwargs, output):
        pixels = kwargs["pixel_values"] if "pixel_values" in kwargs else args[0]  # SmolVLM passes keywords
        self.calls += 1
        self.rows += pixels.shape[0]

    def reset(self):
        self.rows = self.calls = 0
