"""Draw a LIBERO task's camera beside its background, erased and target-mask streams (docs/images/libero_*.png).

``python -m lerobot_tag.envs.libero.pictures --out docs/images`` (needs LIBERO: run it in .venv-libero).
Each panel is shown as the policy sees it, after LeRobot's 180-degree turn of LIBERO images.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ... import naming
from .configs import TagLiberoEnvConfig

SUITES = {"libero_object": 0, "libero_spatial": 0, "libero_goal": 8, "libero_10": 0}  # suite -> task id pictured
PANELS = ("camera", naming.Stream.BACKGROUND, naming.Stream.ERASED, naming.Stream.TARGET_MASK)


def suite_panels(suite: str, task_id: int, size: int, camera: str = "image") -> tuple[list[np.ndarray], str, list[str]]:
    """The four images of ``camera`` right after reset, turned as LeRobot's LiberoProcessorStep turns them."""
    cfg = TagLiberoEnvConfig(task=suite, task_ids=[task_id], observation_height=size, observation_width=size,
                             erased=True, background=True, target_mask=True, stream_cameras=[camera])
    vec = cfg.create_envs(n_envs=1)[suite][task_id]
    try:
        env = vec.envs[0]
        obs, _ = env.reset(seed=0)
        pixels = obs["pixels"]
        keys = [camera] + [naming.stream_key(camera, s) for s in PANELS[1:]]
        return [pixels[k][::-1, ::-1] for k in keys], env.task_description, env.target_names
    finally:
        vec.close()


def save_strip(images: list[np.ndarray], path: Path, gap: int = 4) -> None:
    from PIL import Image

    h, w, _ = images[0].shape
    strip = np.full((h, len(images) * w + (len(images) - 1) * gap, 3), 255, dtype=np.uint8)
    for i, img in enumerate(images):
        strip[:, i * (w + gap) : i * (w + gap) + w] = img
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(strip).save(path, optimize=True)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/images", help="folder for libero_<suite>.png")
    parser.add_argument("--size", type=int, default=224, help="camera resolution (px)")
    args = parser.parse_args(argv)
    for suite, task_id in SUITES.items():
        images, instruction, targets = suite_panels(suite, task_id, args.size)
        path = Path(args.out) / f"{suite}.png"
        save_strip(images, path)
        print(f"{path}: {suite} task {task_id}, {instruction!r}, target {targets}")


if __name__ == "__main__":
    main()
