"""A small LeRobotDataset v3 written by the tests themselves, with counterfactual streams."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_tag import naming
from lerobot_tag.datasets.frame_store import FrameStoreWriter

RES = 64


def write_dataset(
    root: Path, *, with_erased: bool = True, episodes: int = 2, frames: int = 12, erased_storage: str = "image"
) -> Path:
    """Front and wrist cameras, a target-erased front stream (an image feature, or with
    ``erased_storage="sidecar"`` in the frame store), 4-d state and action, one task."""
    image = {"dtype": "image", "shape": (RES, RES, 3), "names": ["height", "width", "channels"]}
    features = {
        "observation.images.front": image,
        "observation.images.wrist": image,
        "observation.state": {"dtype": "float32", "shape": (4,), "names": None},
        "action": {"dtype": "float32", "shape": (4,), "names": None},
    }
    erased = naming.erased_key("observation.images.front")
    sidecar = with_erased and erased_storage == "sidecar"
    if with_erased and not sidecar:
        features[erased] = image
    ds = LeRobotDataset.create(repo_id="local/tag_test", fps=10, features=features, root=root, use_videos=False)
    writer = FrameStoreWriter(root, {erased: (RES, RES, 3)}) if sidecar else None
    rng = np.random.default_rng(0)
    for _ in range(episodes):
        episode = []
        for _ in range(frames):
            frame = {
                "observation.images.front": rng.integers(0, 256, (RES, RES, 3), dtype=np.uint8),
                "observation.images.wrist": rng.integers(0, 256, (RES, RES, 3), dtype=np.uint8),
                "observation.state": rng.standard_normal(4).astype(np.float32),
                "action": rng.standard_normal(4).astype(np.float32),
                "task": "go to the red block",
            }
            if with_erased:
                frame[erased] = rng.integers(0, 256, (RES, RES, 3), dtype=np.uint8)
            episode.append(frame)
        if writer is not None:
            writer.write_episode(
                ds.meta.total_episodes,
                ds.meta.total_frames,
                {erased: [f.pop(erased) for f in episode]},
                states=[f["observation.state"] for f in episode],
            )
        for frame in episode:
            ds.add_frame(frame)
        ds.save_episode()
    ds.finalize()
    return root
