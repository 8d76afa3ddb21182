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
        relative_step,
        # pi05 discretizes the *normalized* state into the prompt, so normalization comes first.
        steps.normalize,
        Pi05PrepareStateTokenizerProcessorStep(max_state_dim=config.max_state_dim),
        TAGTokenizerProcessorStep(
            tokenizer_name=config.resolved_tokenizer_name,
            max_length=config.tokenizer_max_length,
            padding_side="right",
            padding="max_length",
        ),
        steps.to_device,
    ]
    output_steps: list[ProcessorStep] = [
        steps.unnormalize,
        AbsoluteActionsProcessorStep(enabled=config.use_relative_actions, relative_step=relative_step),
        steps.to_cpu,
    ]
    return make_policy_processor_pipelines(input_steps=input_steps, output_steps=output_steps)
