"""TAG's training-time calibration as a dataset transform (a registered LeRobot processor step).

With probability ``prob`` per sample, every guided camera shows its target-erased frame
(``<cam>_erased``) instead of the real one, so the policy learns what to do when the target is
absent and the uncond branch of the guidance means something. Wrist cameras are never swapped.

The swap only happens on training samples, i.e. transitions that carry a ground-truth action; an
observation at inference (``lerobot-eval``, a robot) has none, so it passes unchanged even if an env
provides ``_erased`` streams for ``uncond_mode=erase``. On training samples the counterfactual streams
are dropped after the swap, so they are not moved to the device.

The erased frames come from the batch when the dataset stores them as features, or else from the
dataset's counterfactual frame store (:mod:`lerobot_tag.datasets.frame_store`), which is read only for
the swapped samples: that keeps the calibration's loading cost at about a tenth of a decoded stream.
Either way a swapped frame gets the dataset's image transforms like the camera it replaces: LeRobot's
reader transforms a feature-stored stream as one of its cameras, and the step applies the dataset's own
transforms to each frame it reads from the store (otherwise "un-augmented" would come to mean "uncond").

Under ``accelerate launch`` (one process per rank, LeRobot seeding every rank alike) each rank draws
the decisions for its own slice of one global draw, so the ranks decide independently while their
random streams stay in step, and one process draws exactly what it drew before.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
import torch.distributed as dist

from lerobot.configs import PipelineFeatureType, PolicyFeature
from lerobot.lerobot_types import EnvTransition, TransitionKey
from lerobot.processor import ProcessorStep, ProcessorStepRegistry
from lerobot.utils.constants import OBS_STATE

from .. import naming
from ..datasets import frame_store
from ..datasets.frame_store import FrameStore
from . import training_context

COUNTERFACTUAL_SWAP_STEP = "tag_counterfactual_swap"
# Complementary-data key with the (B,) bool mask of swapped samples, for logging and tests.
SWAPPED_KEY = "tag_counterfactual_swapped"
# A folder to which every process appends its swap decisions (swap-rank<r>.jsonl: the samples' dataset
# indices and whether each was swapped), to check the swap rate and the ranks' independence of a run.
SWAP_LOG_ENV = "LEROBOT_TAG_SWAP_LOG"


def _rank_and_world_size() -> tuple[int, int]:
    if dist.is_available() and dist.is_initialized():
        return dist.get_rank(), dist.get_world_size()
    return 0, 1


def draw_swaps(batch_size: int, prob: float) -> torch.Tensor:
    """(batch_size,) bool: which samples of this rank's batch are swapped.

    Every rank draws one uniform per sample of the global batch from the global torch RNG and keeps its
    own slice: ranks seeded alike make independent decisions, their RNGs stay in step, resume restores
    them (LeRobot saves the torch RNG state), and a single process draws ``torch.rand(batch_size)``.
    """
    rank, world_size = _rank_and_world_size()
    return torch.rand(world_size * batch_size)[rank * batch_size : (rank + 1) * batch_size] < prob


@ProcessorStepRegistry.register(name=COUNTERFACTUAL_SWAP_STEP)
@dataclass
class CounterfactualSwapProcessorStep(ProcessorStep):
    """Swap guided cameras for their ``_erased`` frames with probability ``prob`` (training only).

    Attributes:
        prob: per-sample swap probability (the paper uses 0.1).
        guided_cameras: full camera keys to swap; empty means every camera whose name has no ``wrist``.
        frames_root: the dataset root whose frame store to read when the batch carries no ``_erased``
            stream (default: the run's dataset, below). Not saved: a loaded pipeline reads the store of
            the dataset it is trained on now.

        image_transforms: applied to each frame read from the store, as the dataset's reader applies
            its transforms to each camera; not saved (the dataset's own are used under lerobot-train).

    While ``lerobot-train`` trains a TAG policy, the run's own probability, cameras and image transforms
    (:mod:`.training_context`) take precedence over ``prob``, ``guided_cameras`` and
    ``image_transforms``; a loaded step holds the first two from the run that saved it.
    """

    prob: float = 0.1
    guided_cameras: list[str] = field(default_factory=list)
    frames_root: str | None = None
    # Transforms for frames read from the store (one (C, H, W) frame at a time, as LeRobot's reader
    # calls them); lerobot-train's dataset's own are used when the policy came from make_policy.
    image_transforms: Callable | None = field(default=None, repr=False)
    _store: FrameStore | None = field(default=None, init=False, repr=False)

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
        context = training_context.current()
        prob = self.prob if context is None else context.counterfactual_prob
        guided = self.guided_cameras if context is None else list(context.guided_cameras)
        cameras = guided or naming.default_guided_cameras(observation)
        swapped = None
        if prob > 0:
            if not cameras:
                raise ValueError(
                    "counterfactual training found no guided camera (every camera is a wrist camera); "
                    "set --policy.guided_cameras or --policy.counterfactual_prob=0."
                )
            batch_size = observation[cameras[0]].shape[0]
            swapped = draw_swaps(batch_size, prob)
            in_batch = [c for c in cameras if naming.erased_key(c) in observation]
            for cam in in_batch:
                real, erased = observation[cam], observation[naming.erased_key(cam)]
                where = swapped.to(real.device).view(-1, *([1] * (real.ndim - 1)))
                observation[cam] = torch.where(where, erased.to(real.dtype), real)
            stored = [c for c in cameras if c not in in_batch]
            if stored:
                self._swap_from_store(observation, stored, swapped, transition, context)
        for key in [k for k in observation if naming.is_counterfactual_key(k)]:
            del observation[key]
        new_transition = dict(transition)
        new_transition[TransitionKey.OBSERVATION] = observation
        if swapped is not None:
            complementary = dict(transition.get(TransitionKey.COMPLEMENTARY_DATA) or {})
            complementary[SWAPPED_KEY] = swapped
            new_transition[TransitionKey.COMPLEMENTARY_DATA] = complementary
            if os.environ.get(SWAP_LOG_ENV):
                _log_swaps(
                    Path(os.environ[SWAP_LOG_ENV]),
                    complementary.get("index"),
                    swapped,
                    transformed=self._transforms(context) is not None,
                )
        return new_transition

    def _transforms(self, context: training_context.TrainingContext | None) -> Callable | None:
        """The image transforms for frames read from the store: the running dataset's, else the step's."""
        return (context.image_transforms if context is not None else None) or self.image_transforms

    def _store_for(self, cameras: list[str], context: training_context.TrainingContext | None) -> FrameStore:
        root = self.frames_root or (context.dataset_root if context is not None else None)
        missing = [naming.erased_key(c) for c in cameras]
        repo_id = context.repo_id if context is not None else None
        if root is not None and (self._store is None or self._store.root != Path(root)):
            self._store = FrameStore(root, repo_id=repo_id) if frame_store.has_store(root) else None
        store = self._store if root is not None else None
        if store is None or any(k not in store for k in missing):
            where = f"the frame store of {root}" if root is not None else "a frame store (no dataset root is known)"
            hint = f" {frame_store.download_hint(root, repo_id)}" if root is not None and store is None else ""
            raise ValueError(
                f"counterfactual training needs the target-erased streams {missing}, which neither the batch "
                f"nor {where} holds. Record the dataset with lerobot-tag-record (simulation) or add them with "
                "lerobot-tag-synthesize (real data), or train without calibration: "
                f"--policy.counterfactual_prob=0.{hint}"
            )
        return store

    def _swap_from_store(
        self,
        observation: dict,
        cameras: list[str],
        swapped: torch.Tensor,
        transition: EnvTransition,
        context: training_context.TrainingContext | None,
    ) -> None:
        store = self._store_for(cameras, context)
        if not swapped.any():
            return
        complementary = transition.get(TransitionKey.COMPLEMENTARY_DATA) or {}
        if "index" not in complementary or "episode_index" not in complementary:
            raise ValueError(
                "swapping in stored erased frames needs each sample's dataset 'index' and 'episode_index' "
                "(LeRobotDataset items carry both); keep them in the training batch."
            )
        rows = swapped.nonzero().flatten()
        episodes = torch.as_tensor(complementary["episode_index"]).flatten()[rows].tolist()
        indices = torch.as_tensor(complementary["index"]).flatten()[rows].tolist()
        states = observation.get(OBS_STATE)
        if states is not None and states.ndim == 3:
            states = states[:, -1]  # an observation window (B, T, D): the sample's own frame is the last
        states = None if states is None else states[rows]
        for cam in cameras:
            real = observation[cam]
            # Policies with observation_delta_indices (SmolVLA: [0]) get cameras as (B, T, C, H, W).
            window = real.ndim == 5
            if window and real.shape[1] != 1:
                raise ValueError(
                    f"{cam} comes as a window of {real.shape[1]} frames (n_obs_steps > 1), but the frame store "
                    "holds each sample's own erased frame only; store the erased stream as a LeRobot feature "
                    "(lerobot-tag-record --stream_storage=image) so the dataset windows it too, or use n_obs_steps=1."
                )
            frames = store.read(naming.erased_key(cam), episodes, indices, states=states)
            transforms = self._transforms(context)
            if transforms is not None:
                frames = torch.stack([transforms(frame) for frame in frames])
            if frames.shape[1:] != real.shape[-3:]:
                raise ValueError(
                    f"stored {naming.erased_key(cam)} frames have shape {tuple(frames.shape[1:])}, the camera "
                    f"{tuple(real.shape[-3:])}; store the streams at the camera's resolution."
                )
            real = real.clone()
            frames = frames.to(device=real.device, dtype=real.dtype)
            real[rows.to(real.device)] = frames[:, None] if window else frames
            observation[cam] = real

    def get_config(self) -> dict[str, Any]:
        return {"prob": self.prob, "guided_cameras": list(self.guided_cameras)}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        # Inference keeps the streams (uncond modes read them); training drops them per batch.
        return features


def _log_swaps(folder: Path, indices: Any, swapped: torch.Tensor, *, transformed: bool) -> None:
    rank, world_size = _rank_and_world_size()
    folder.mkdir(parents=True, exist_ok=True)
    index = [] if indices is None else torch.as_tensor(indices).flatten().tolist()
    line = {
        "rank": rank,
        "world_size": world_size,
        "pid": os.getpid(),
        "index": index,
        "swapped": swapped.tolist(),
        "store_frames_transformed": transformed,
    }
    with open(folder / f"swap-rank{rank}.jsonl", "a") as f:
        f.write(json.dumps(line) + "\n")
