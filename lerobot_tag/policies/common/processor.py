"""The steps every TAG preprocessor adds to its base policy's pipeline.

Each TAG type's ``processor_<type>.py`` keeps its base's own order of steps (pi0, pi05 and SmolVLA
order them differently) and takes the TAG steps from here: the counterfactual swap (after the batch
dimension, on the CPU batch), the tokenizer that knows the built-in word tokenizers, and the
relative/absolute action pair of the PaliGemma policies.
"""

from __future__ import annotations

from lerobot.processor import AbsoluteActionsProcessorStep, RelativeActionsProcessorStep

from ...counterfactual import CounterfactualSwapProcessorStep
from .tokenizer import TAGTokenizerProcessorStep


def swap_step(config, frames_root: str | None = None) -> CounterfactualSwapProcessorStep:
    """The training-time swap of the config's guided cameras; ``frames_root`` names the dataset whose
    frame store it reads (default: the one ``make_policy`` built the policy for)."""
    guided = config.guided_camera_keys if config.image_features else []
    return CounterfactualSwapProcessorStep(
        prob=config.counterfactual_prob, guided_cameras=guided, frames_root=frames_root
    )


def tokenizer_step(config, **kwargs) -> TAGTokenizerProcessorStep:
    """LeRobot's tokenizer step on the config's tokenizer (a built-in word tokenizer for small sizes)."""
    return TAGTokenizerProcessorStep(
        tokenizer_name=config.resolved_tokenizer_name,
        max_length=config.tokenizer_max_length,
        padding_side="right",
        **kwargs,
    )


def relative_action_steps(config) -> tuple[RelativeActionsProcessorStep, AbsoluteActionsProcessorStep]:
    """pi0's and pi05's relative-actions step and its inverse for the postprocessor."""
    relative = RelativeActionsProcessorStep(
        enabled=config.use_relative_actions,
        exclude_joints=getattr(config, "relative_exclude_joints", []),
        action_names=getattr(config, "action_feature_names", None),
    )
    return relative, AbsoluteActionsProcessorStep(enabled=config.use_relative_actions, relative_step=relative)
