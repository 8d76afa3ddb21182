"""Reading source episodes and writing the output dataset, only through LeRobot's dataset API."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import DEFAULT_FEATURES

from lerobot_tag import naming


def open_source(repo_id: str, root: str | None) -> LeRobotDataset:
    """The input dataset, read-only. A local root must already be a LeRobotDataset v3."""
    if root is not None:
        info = Path(root) / "meta" / "info.json"
        if not info.is_file():
            raise FileNotFoundError(
                f"--dataset.root={root} is not a LeRobotDataset (no meta/info.json). Point it at the "
                "dataset directory, or drop --dataset.root to fetch --dataset.repo_id from the hub."
            )
    return LeRobotDataset(repo_id, root=root, return_uint8=True)


def resolve_cameras(requested: list[str], dataset: LeRobotDataset) -> list[str]:
    """Full camera keys; default: every non-wrist camera (TAG never guides the wrist view)."""
    cams = naming.model_camera_keys(dataset.meta.camera_keys)
    if not cams:
        raise ValueError(f"dataset {dataset.repo_id} has no camera features; nothing to synthesize.")
    if not requested:
        chosen = naming.default_guided_cameras(cams)
        if not chosen:
            raise ValueError(f"every camera of {dataset.repo_id} is a wrist camera; name one with --cameras=...")
        return chosen
    keys = [naming.camera_key(c) for c in requested]
    unknown = [k for k in keys if k not in cams]
    if unknown:
        raise ValueError(
            f"--cameras: {[naming.camera_name(k) for k in unknown]} not in the dataset; "
            f"its cameras are {[naming.camera_name(c) for c in cams]}."
        )
    existing = [naming.erased_key(k) for k in keys if naming.erased_key(k) in dataset.meta.features]
    if existing:
        raise ValueError(f"the dataset already has {existing}; synthesize from the dataset without them.")
    return keys


def to_uint8_hwc(image) -> np.ndarray:
    """A frame as LeRobot returns it (uint8 or float [0, 1], CHW or HWC) -> uint8 HWC."""
    a = image.numpy() if isinstance(image, torch.Tensor) else np.asarray(image)
    if a.ndim == 3 and a.shape[0] in (1, 3) and a.shape[-1] not in (1, 3):
        a = np.moveaxis(a, 0, -1)
    if a.dtype != np.uint8:
        a = np.clip(np.round(a.astype(np.float32) * 255.0), 0, 255).astype(np.uint8)
    return a


def episode_range(dataset: LeRobotDataset, episode: int) -> range:
    ep = dataset.meta.episodes[episode]
    return range(int(ep["dataset_from_index"]), int(ep["dataset_to_index"]))


def read_episode(dataset: LeRobotDataset, episode: int) -> list[dict]:
    """Every frame of one source episode (the dataset is opened over all episodes: index == row)."""
    return [dataset[i] for i in episode_range(dataset, episode)]


def camera_frames(items: list[dict], camera: str) -> np.ndarray:
    return np.stack([to_uint8_hwc(it[camera]) for it in items])


def user_feature_keys(dataset: LeRobotDataset) -> list[str]:
    return [k for k in dataset.meta.features if k not in DEFAULT_FEATURES]


def output_features(dataset: LeRobotDataset, cameras: list[str], streams: list[str]) -> dict:
    """Source features plus, per camera, ``_erased`` + ``_target_mask`` and/or ``_background``.

    ``_erased`` / ``_background`` copy the camera's dtype (image or video) and shape; masks are images.
    """
    features = {}
    for k in user_feature_keys(dataset):
        ft = {kk: vv for kk, vv in dataset.meta.features[k].items() if kk != "info"}
        features[k] = ft
    for cam in cameras:
        base = {kk: vv for kk, vv in dataset.meta.features[cam].items() if kk != "info"}
        new = []
        if "erased" in streams:
            new += [naming.erased_key(cam), naming.target_mask_key(cam)]
        if "background" in streams:
            new.append(naming.background_key(cam))
        for key in new:
            features[key] = dict(base)
        if naming.target_mask_key(cam) in features:
            # Masks stay exact: PNG images, not lossy video (as the env recorder stores them too).
            features[naming.target_mask_key(cam)]["dtype"] = "image"
    return features


def frame_for_output(item: dict, dataset: LeRobotDataset) -> dict:
    """One source row in the form ``add_frame`` takes (images uint8 HWC, tensors as numpy)."""
    frame = {}
    for k in user_feature_keys(dataset):
        v = item[k]
        ft = dataset.meta.features[k]
        if ft["dtype"] in ("image", "video"):
            frame[k] = to_uint8_hwc(v)
        elif isinstance(v, torch.Tensor):
            arr = v.numpy()
            frame[k] = arr.reshape(ft["shape"]) if arr.size == int(np.prod(ft["shape"])) else arr
        else:
            frame[k] = v
    frame["task"] = item["task"]
    return frame
