"""A small LeRobotDataset v3 written by the tests themselves, with counterfactual streams."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_tag import naming

RES = 64


def write_dataset(root: Path, *, with_erased: bool = True, episodes: int = 2, frames: int = 12) -> Path:
    """Front and wrist cameras, a target-erased front stream, 4-d state and action, one task."""
    image = {"dtype": "image", "shape": (RES, RES, 3), "names": ["height", "width", "channels"]}
    features = {
        "observation.images.front": image,
        "observation.images.wrist": image,
        "observation.state": {"dtype": "float32", "shape": (4,), "names": None},
        "action": {"dtype": "float32", "shape": (4,), "names": None},
    }
    if with_erased:
        features[naming.erased_key("observation.images.front")] = image
    ds = LeRobotDataset.create(repo_id="local/tag_test", fps=10, features=features, root=root, use_videos=False)
    rng = np.random.default_rng(0)
    for _ in range(episodes):
        for _ in range(frames):
            frame = {
                "observation.images.front": rng.integers(0, 256, (RES, RES, 3), dtype=np.uint8),
                "observation.images.wrist": rng.integers(0, 256, (RES, RES, 3), dtype=np.uint8),
                "observation.state": rng.standard_normal(4).astype(np.float32),
                "action": rng.standard_normal(4).astype(np.float32),
                "task": "go to the red block",
            }
            if with_erased:
                frame[naming.erased_key("observation.images.front")] = rng.integers(0, 256, (RES, RES, 3), dtype=np.uint8)
            ds.add_frame(frame)
        ds.save_episode()
    ds.finalize()
    return root
