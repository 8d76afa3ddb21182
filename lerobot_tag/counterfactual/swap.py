"""TAG's training-time calibration as a dataset transform (a registered LeRobot processor step).

With probability ``prob`` per sample, every guided camera shows its target-erased frame
(``<cam>_erased``) instead of the real one, so the policy learns what to do when the target is
absent and the uncond branch of the guidance means something. Wrist cameras are never swapped.

The swap only happens on training samples, i.e. transitions that carry a ground-truth action; an
observation at inference (``lerobot-eval``, a robot) has none, so it passes unchanged even if an env
provides ``_erased`` streams for ``uncond_mode=erase``. On training samples the counterfactual streams
are dropped after the swap, so they are not moved to the device.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import torch

from lerobot.configs import PipelineFeatureType, PolicyFeature
from lerobot.lerobot_types import EnvTransition, TransitionKey
from lerobot.processor import ProcessorStep, ProcessorStepRegistry

from .. import naming

COUNTERFACTUAL_SWAP_STEP = "tag_counterfactual_swap"
# Complementary-data key with the (B,) bool mask of swapped samples, for logging and tests.
SWAPPED_KEY = "tag_counterfactual_swapped"


@ProcessorStepRegistry.register(name=COUNTERFACTUAL_SWAP_STEP)
@dataclass
class CounterfactualSwapProcessorStep(ProcessorStep):
    """Swap guided cameras for their ``_erased`` frames with probability ``prob`` (training only).

    Attributes:
        prob: per-sample swap probability (the paper uses 0.1).
        guided_cameras: full camera keys to swap; empty means every camera whose name has no ``wrist``.
    """

    prob: float = 0.1
    guided_cameras: list[str] = field(default_factory=list)

    def __post_init__(self):
        if not 0.0 <= self.prob <= 1.0:
            raise ValueError(f"prob={self.prob} must be in [0, 1]")
        wrist = [c for c in self.guided_cameras if naming.is_wrist_camera(c)]
        if wrist:
            raise ValueError(f"guided_cameras {wrist} are wrist cameras, which are never swapped")

    def __call__(self, transition: EnvTransition) -> EnvTransition:
        observation = transition.get(TransitionKey.OBSERVATION)
        if transition.get(TransitionKey.ACTION) is None or not observation:
            return transition  # inference: never swap
        observation = dict(observation)
        cameras = self.guided_cameras or naming.default_guided_cameras(observation)
        swapped = None
        if self.prob > 0:
            if not cameras:
                raise ValueError(
                    "counterfactual training found no guided camera (every camera is a wrist camera); "
                    "set --policy.guided_cameras or --policy.counterfactual_prob=0."
                )
            missing = [naming.erased_key(c) for c in cameras if naming.erased_key(c) not in observation]
            if missing:
                raise ValueError(
                    f"counterfactual training needs the target-erased streams {missing}, which this dataset "
                    "lacks. Record the dataset with lerobot-tag-record (simulation) or add them with "
                    "lerobot-tag-synthesize (real data), or train without calibration: "
                    "--policy.counterfactual_prob=0."
                )
            batch_size = observation[cameras[0]].shape[0]
            swapped = torch.rand(batch_size) < self.prob
            for cam in cameras:
                real, erased = observation[cam], observation[naming.erased_key(cam)]
                where = swapped.to(real.device).view(-1, *([1] * (real.ndim - 1)))
                observation[cam] = torch.where(where, erased.to(real.dtype), real)
        for key in [k for k in observation if naming.is_counterfactual_key(k)]:
            del observation[key]
        new_transition = dict(transition)
        new_transition[TransitionKey.OBSERVATION] = observation
        if swapped is not None:
            complementary = dict(transition.get(TransitionKey.COMPLEMENTARY_DATA) or {})
            complementary[SWAPPED_KEY] = swapped
            new_transition[TransitionKey.COMPLEMENTARY_DATA] = complementary
        return new_transition

    def get_config(self) -> dict[str, Any]:
        return {"prob": self.prob, "guided_cameras": list(self.guided_cameras)}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        # Inference keeps the streams (uncond modes read them); training drops them per batch.
        return features
