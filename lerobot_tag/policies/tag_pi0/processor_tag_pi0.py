"""Pre/post-processors of tag_pi0: pi0's pipeline plus TAG's counterfactual swap step.

Order (as pi0's): rename -> batch dim -> **counterfactual swap** -> newline -> tokenize -> device ->
relative actions -> normalize. The swap runs on the CPU batch before it is moved to the device, and
the tokenizer step resolves the locally built tokenizer of the small sizes by name (no hub access).
"""

from __future__ import annotations

from typing import Any

import torch

from lerobot.policies.pi0.processor_pi0 import Pi0NewLineProcessor
from lerobot.processor import (
    PolicyAction,
    PolicyProcessorPipeline,
    make_default_policy_processor_steps,
    make_policy_processor_pipelines,
)

from ..common.processor import relative_action_steps, swap_step, tokenizer_step
from .configuration_tag_pi0 import TAGPI0Config


def make_tag_pi0_pre_post_processors(
    config: TAGPI0Config,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
    frames_root: str | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """pi0's pipelines with the swap step; ``frames_root`` names the dataset whose counterfactual frame
    store the swap reads (default: the one ``make_policy`` built the policy for)."""
    steps = make_default_policy_processor_steps(config, dataset_stats)
    relative, absolute = relative_action_steps(config)
    input_steps = [
        steps.rename_observations,
        steps.add_batch_dim,
        swap_step(config, frames_root),
        Pi0NewLineProcessor(),
        tokenizer_step(config, padding="max_length"),
        steps.to_device,
        relative,
        steps.normalize,
    ]
    output_steps = [steps.unnormalize, absolute, steps.to_cpu]
    return make_policy_processor_pipelines(input_steps=input_steps, output_steps=output_steps)
