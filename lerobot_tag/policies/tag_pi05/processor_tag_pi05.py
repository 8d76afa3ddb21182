"""Pre/post-processors of tag_pi05: pi05's pipeline plus TAG's counterfactual swap step.

Order (as pi05's): rename -> batch dim -> **counterfactual swap** -> relative actions -> normalize ->
state into the prompt -> tokenize -> device. The swap runs on the CPU batch before normalization
(cameras are not normalized), and the tokenizer step resolves the small sizes' local tokenizer by name.
"""

from __future__ import annotations

from typing import Any

import torch

from lerobot.policies.pi05.processor_pi05 import Pi05PrepareStateTokenizerProcessorStep
from lerobot.processor import (
    PolicyAction,
    PolicyProcessorPipeline,
    make_default_policy_processor_steps,
    make_policy_processor_pipelines,
)

from ..common.processor import relative_action_steps, swap_step, tokenizer_step
from .configuration_tag_pi05 import TAGPI05Config


def make_tag_pi05_pre_post_processors(
    config: TAGPI05Config,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
    frames_root: str | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """pi05's pipelines with the swap step; ``frames_root`` names the dataset whose counterfactual frame
    store the swap reads (default: the one ``make_policy`` built the policy for)."""
    steps = make_default_policy_processor_steps(config, dataset_stats)
    relative, absolute = relative_action_steps(config)
    input_steps = [
        steps.rename_observations,
        steps.add_batch_dim,
        swap_step(config, frames_root),
        relative,
        # pi05 discretizes the *normalized* state into the prompt, so normalization comes first.
        steps.normalize,
        Pi05PrepareStateTokenizerProcessorStep(max_state_dim=config.max_state_dim),
        tokenizer_step(config, padding="max_length"),
        steps.to_device,
    ]
    output_steps = [steps.unnormalize, absolute, steps.to_cpu]
    return make_policy_processor_pipelines(input_steps=input_steps, output_steps=output_steps)
