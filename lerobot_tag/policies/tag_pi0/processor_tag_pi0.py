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
    AbsoluteActionsProcessorStep,
    PolicyAction,
    PolicyProcessorPipeline,
    ProcessorStep,
    RelativeActionsProcessorStep,
    make_default_policy_processor_steps,
    make_policy_processor_pipelines,
)

from ...counterfactual import CounterfactualSwapProcessorStep
from ..common.tokenizer import TAGTokenizerProcessorStep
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
    relative_step = RelativeActionsProcessorStep(
        enabled=config.use_relative_actions,
        exclude_joints=getattr(config, "relative_exclude_joints", []),
        action_names=getattr(config, "action_feature_names", None),
    )
    steps = make_default_policy_processor_steps(config, dataset_stats)
    guided = config.guided_camera_keys if config.image_features else []
    input_steps: list[ProcessorStep] = [
        steps.rename_observations,
        steps.add_batch_dim,
        CounterfactualSwapProcessorStep(
            prob=config.counterfactual_prob, guided_cameras=guided, frames_root=frames_root
        ),
        Pi0NewLineProcessor(),
        TAGTokenizerProcessorStep(
            tokenizer_name=config.resolved_tokenizer_name,
            max_length=config.tokenizer_max_length,
            padding_side="right",
            padding="max_length",
        ),
        steps.to_device,
        relative_step,
        steps.normalize,
    ]
    output_steps: list[ProcessorStep] = [
        steps.unnormalize,
        AbsoluteActionsProcessorStep(enabled=config.use_relative_actions, relative_step=relative_step),
        steps.to_cpu,
    ]
    return make_policy_processor_pipelines(input_steps=input_steps, output_steps=output_steps)
