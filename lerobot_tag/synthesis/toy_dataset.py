"""A small synthetic LeRobotDataset with exact counterfactual streams.

A textured table with a few coloured blocks and a gray "arm" bar; the target block moves along a
path. Because the frames are drawn, the target-erased frame and the target mask are exact (drawn
without the target), like the MuJoCo recorder's streams. Used by the tests and as the benchmark's
fallback input when no recorded env dataset is at hand.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lerobot_tag import naming

COLORS = {"red": (220, 40, 40), "green": (40, 180, 60), "blue": (40, 70, 220), "yellow": (230, 210, 40)}


def _table(h: int, w: int, rng: np.random.Generator) -> np.ndarray:
    yy, xx = np.mgrid[0:h, 0:w]
    base = np.stack([150 + 30 * np.sin(xx / 7.0), 120 + 25 * np.cos(yy / 5.0), 90 + 20 * np.sin((xx + yy) / 9.0)], -1)
    return np.clip(base + rng.normal(0, 6, (h, w, 3)), 0, 255).astype(np.uint8)


def render_episode(num_frames: int, height: int, width: int, seed: int, target: str = "red"):
    """(frames, erased, masks) for one episode; masks are boolean (T, H, W). The exact background (no arm,
    no blocks) is the bare table: ``background(height, width, seed)``."""
    rng = np.random.default_rng(seed)
    table = _table(height, width, rng)
    s = max(4, height // 8)
    names = list(COLORS)
    spots = {n: (int(rng.integers(s, height - 2 * s)), int(rng.integers(s, width - 2 * s))) for n in names}
    start, end = np.array(spots[target], float), np.array([height // 2, width // 2], float)
    frames, erased, masks = [], [], []
    for t in range(num_frames):
        scene = table.copy()
        arm_x = int(width * (0.2 + 0.5 * t / max(1, num_frames - 1)))
        scene[: height // 3, arm_x : arm_x + max(3, width // 16)] = (90, 90, 95)
        for n in names:
            if n != target:
                y, x = spots[n]
                scene[y : y + s, x : x + s] = COLORS[n]
        no_target = scene.copy()
        y, x = (start + (end - start) * t / max(1, num_frames - 1)).astype(int)
        scene[y : y + s, x : x + s] = COLORS[target]
        mask = np.zeros((height, width), bool)
        mask[y : y + s, x : x + s] = True
        frames.append(scene)
        erased.append(no_target)
        masks.append(mask)
    return np.stack(frames), np.stack(erased), np.stack(masks)


def background(height: int, width: int, seed: int) -> np.ndarray:
    """The episode's scene with the arm and every block removed (the table ``render_episode`` drew on)."""
    return _table(height, width, np.random.default_rng(seed))


def write_toy_dataset(
    root: str | Path,
    repo_id: str = "local/toy_tag",
    num_episodes: int = 3,
    num_frames: int = 6,
    height: int = 48,
    width: int = 64,
    use_videos: bool = False,
    with_ground_truth: bool = True,
    wrist: bool = False,
    fps: int = 10,
    with_background: bool = False,
):
    """Write the dataset with LeRobot's own writer; ``with_ground_truth`` adds exact ``_erased``/``_target_mask``
    (and, with ``with_background``, ``_background``)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from .masks import to_mask_image

    cam = naming.camera_key("front")
    kind = "video" if use_videos else "image"
    img = {"dtype": kind, "shape": (height, width, 3), "names": ["height", "width", "channels"]}
    features = {
        cam: dict(img),
        "observation.state": {"dtype": "float32", "shape": (2,), "names": ["x", "y"]},
        "action": {"dtype": "float32", "shape": (2,), "names": ["dx", "dy"]},
    }
    if wrist:
        features[naming.camera_key("wrist")] = dict(img)
    if with_ground_truth:
        features[naming.erased_key(cam)] = dict(img)
        features[naming.target_mask_key(cam)] = dict(img)
        if with_background:
            features[naming.background_key(cam)] = dict(img)
    ds = LeRobotDataset.create(repo_id=repo_id, fps=fps, features=features, root=root, use_videos=use_videos)
    targets = list(COLORS)
    for ep in range(num_episodes):
        target = targets[ep % 2]
        frames, erased, masks = render_episode(num_frames, height, width, seed=ep, target=target)
        bg = background(height, width, seed=ep)
        for t in range(num_frames):
            frame = {
                cam: frames[t],
                "observation.state": np.array([t, ep], np.float32),
                "action": np.array([1.0, -1.0], np.float32),
                "task": f"pick up the {target} block",
            }
            if wrist:
                frame[naming.camera_key("wrist")] = frames[t][::-1].copy()
            if with_ground_truth:
                frame[naming.erased_key(cam)] = erased[t]
                frame[naming.target_mask_key(cam)] = to_mask_image(masks[t])
                if with_background:
                    frame[naming.background_key(cam)] = bg
            ds.add_frame(frame)
        ds.save_episode()
    ds.finalize()
    return ds
