"""The TAG section of a TAG policy's model card (LeRobot's card, plus what a reader needs to rerun it)."""

from __future__ import annotations

from huggingface_hub import ModelCard

from .config import TAGConfigMixin


def add_tag_section(card: ModelCard, config: TAGConfigMixin) -> ModelCard:
    guided = config.guided_cameras if config.guided_cameras is not None else "every non-wrist camera"
    section = f"""
## Target-Agnostic Guidance (TAG)

This is a `{config.type}` policy: LeRobot's {config.tag_base_type} with Target-Agnostic Guidance. At every
Euler denoising step the action expert is evaluated on the real observation and on a target-agnostic one (guided
cameras replaced, the wrist camera kept), and the velocities are combined as
`v = v_uncond + w * (v_cond - v_uncond)`. During training, guided cameras showed a target-erased
frame with probability `counterfactual_prob`.

| setting | value |
|---|---|
| guidance_scale (w) | {config.guidance_scale} |
| guidance_interval | {config.guidance_interval or "every step"} |
| uncond_mode | {config.uncond_mode} |
| counterfactual_prob | {config.counterfactual_prob} |
| guided_cameras | {guided} |
| model_size | {config.model_size} |
| denoising steps | {config.denoising_steps} |

Evaluate with another scale or unconditional image, e.g.
`lerobot-eval --policy.path=<this repo> --policy.guidance_scale=1.5 --policy.uncond_mode=black`
(requires `pip install lerobot_policy_tag`).
"""
    card.text = card.text.rstrip() + "\n" + section
    return card
