"""Tiny tag_smolvla models, batches, a plain LeRobot SmolVLA twin, and a vision-tower call counter."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from safetensors.torch import save_file

from lerobot.policies.smolvla.configuration_smolvla import SmolVLAConfig
from lerobot.policies.smolvla.modeling_smolvla import SmolVLAPolicy

from lerobot_tag.policies.tag_smolvla.configuration_tag_smolvla import TAGSmolVLAConfig
from lerobot_tag.policies.tag_smolvla.modeling_tag_smolvla import TAGSmolVLAPolicy
from lerobot_tag.policies.tag_smolvla.processor_tag_smolvla import make_tag_smolvla_pre_post_processors
from lerobot_tag.policies.tag_smolvla.smolvlm_config import local_smolvlm

from . import helpers

NUM_STEPS = 10  # SmolVLA's default number of Euler steps


def make_config(**overrides) -> TAGSmolVLAConfig:
    return helpers.make_config(helpers.SMOLVLA, **overrides)


def make_policy(seed: int = 0, **overrides) -> TAGSmolVLAPolicy:
    return helpers.make_policy(seed, helpers.SMOLVLA, **overrides)


def preprocess(policy, obs: dict) -> dict:
    pre, _ = make_tag_smolvla_pre_post_processors(policy.config)
    return pre(dict(obs))


def base_config(config: TAGSmolVLAConfig) -> SmolVLAConfig:
    """A plain ``smolvla`` config with every SmolVLA field of ``config``."""
    values = {f.name: getattr(config, f.name) for f in dataclasses.fields(SmolVLAConfig) if f.init}
    return SmolVLAConfig(**values)


def plain_smolvla(policy: TAGSmolVLAPolicy) -> SmolVLAPolicy:
    """LeRobot's own ``SmolVLAPolicy`` with the same config and (strictly loaded) weights."""
    with local_smolvlm(policy.config):  # the tiny VLM's two hub calls, answered locally
        plain = SmolVLAPolicy(base_config(policy.config))
    plain.load_state_dict(policy.state_dict(), strict=True)
    return plain.eval()


def write_smolvla_checkpoint(policy: TAGSmolVLAPolicy, path: Path) -> None:
    """A checkpoint as LeRobot's smolvla writes it: a ``smolvla`` config and SmolVLA's parameter names."""
    base_config(policy.config)._save_pretrained(path)
    save_file({k: v.clone().contiguous() for k, v in policy.state_dict().items()}, str(path / "model.safetensors"))


class VisionCalls:
    """Counts images embedded by SmolVLM's vision tower (batch rows, summed over calls)."""

    def __init__(self, policy):
        self.rows = 0
        self.calls = 0
        tower = policy.model.vlm_with_expert.get_vlm_model().vision_model
        self._handle = tower.register_forward_hook(self._hook, with_kwargs=True)

    def _hook(self, module, args, kwargs, output):
        pixels = kwargs["pixel_values"] if "pixel_values" in kwargs else args[0]
        self.calls += 1
        self.rows += pixels.shape[0]

    def reset(self):
        self.rows = self.calls = 0
