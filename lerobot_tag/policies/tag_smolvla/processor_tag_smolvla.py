"""Pre/post-processors of tag_smolvla: SmolVLA's pipeline plus TAG's counterfactual swap step.

Order (as SmolVLA's): rename -> batch dim -> **counterfactual swap** -> newline -> tokenize -> device ->
normalize. The swap runs on the CPU batch before it is moved to the device, and the tokenizer step
resolves the locally built word tokenizer of the small sizes by name (no hub access).
"""

from __future__ import annotations

from typing import Any

import torch

from lerobot.processor import (
    NewLineTaskProcessorStep,
    PolicyAction,
    PolicyProcessorPipeline,
    make_default_policy_processor_steps,
    make_policy_processor_pipelines,
)

from ..common.processor import swap_step, tokenizer_step
from .configuration_tag_smolvla import TAGSmolVLAConfig


def make_tag_smolvla_pre_post_processors(
    config: TAGSmolVLAConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
    frames_root: str | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """SmolVLA's pipelines with the swap step; ``frames_root`` names the dataset whose counterfactual
    frame store the swap reads (default: the one ``make_policy`` built the policy for)."""
    steps = make_default_policy_processor_steps(config, dataset_stats)
    input_steps = [
        steps.rename_observations,
        steps.add_batch_dim,
        swap_step(config, frames_root),
        NewLineTaskProcessorStep(),
        tokenizer_step(config, padding=config.pad_language_to),
        steps.to_device,
        steps.normalize,
    ]
    output_steps = [steps.unnormalize, steps.to_cpu]
    return make_policy_processor_pipelines(input_steps=input_steps, output_steps=output_steps)
