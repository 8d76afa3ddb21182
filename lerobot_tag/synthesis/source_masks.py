"""``--masks=dataset``: the target masks of the erased stream read from the source dataset.

Simulated data (``lerobot-tag-record --env.target_mask=true``) and users who already have masks carry a
``<cam>_target_mask`` stream, as a LeRobot feature or in the dataset's counterfactual frame store; with it
the pipeline needs no parsing, detection or tracking for the erased stream. The masks are read as they are
(0/255, three channels) and dilated by the pipeline like tracked ones.
"""

from __future__ import annotations

import numpy as np

from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import OBS_STATE

from lerobot_tag import naming
from lerobot_tag.datasets import episode_io, frame_store

from . import masks as mask_ops

FEATURE, STORE = "feature", "frame store"


def locate(source: LeRobotDataset, cameras: list[str]) -> dict[str, str]:
    """Where each camera's ``_target_mask`` lives (a feature wins over the frame store); raises naming
    the fix when a camera has none."""
    store = frame_store.FrameStore(source.root) if frame_store.has_store(source.root) else None
    where, missing = {}, []
    for cam in cameras:
        key = naming.target_mask_key(cam)
        if key in source.meta.features:
            where[cam] = FEATURE
        elif store is not None and key in store:
            where[cam] = STORE
        else:
            missing.append(key)
    if missing:
        raise ValueError(
            f"--masks=dataset: {source.root} has no {', '.join(missing)} (neither a feature nor in its "
            f"counterfactual frame store). Record the masks with the data (lerobot-tag-record "
            "--env.target_mask=true), add them as that feature (uint8 0/255 images), or drop --masks=dataset "
            "to detect and track the target with the models."
        )
    return where


def read(source: LeRobotDataset, episode: int, items: list[dict], camera: str, where: str) -> np.ndarray:
    """Boolean (T, H, W) target masks of one episode, undilated, checked against the camera's frame size."""
    key = naming.target_mask_key(camera)
    if where == FEATURE:
        masks = np.stack([mask_ops.from_mask_image(episode_io.to_uint8_hwc(it[key])) for it in items])
    else:
        indices = list(episode_io.episode_range(source, episode))
        states = None
        if OBS_STATE in items[0]:  # the store checks that its frames belong to these samples
            import torch

            states = torch.stack([it[OBS_STATE] for it in items])
        images = frame_store.FrameStore(source.root, max_open_episodes=4).read(
            key, [episode] * len(indices), indices, states=states
        )
        masks = np.stack([mask_ops.from_mask_image(m) for m in images.numpy()])
    frame_hw = tuple(episode_io.to_uint8_hwc(items[0][camera]).shape[:2])
    if masks.shape[1:] != frame_hw:
        raise ValueError(f"{key} of episode {episode} is {masks.shape[1:]}, its camera frames {frame_hw}.")
    return masks
