"""Draw one picture per task: original, erased, background (and target mask) for both cameras.

    MUJOCO_GL=egl python -m lerobot_tag.envs.pictures --out docs/images

or save one camera's static background as a PNG, the file a robot would photograph of its empty scene
(for ``--policy.background_images``; without perturbations it is the same for every seed of a task):

    MUJOCO_GL=egl python -m lerobot_tag.envs.pictures --background=reach --size=64 --out=background_front.png

The frame is taken from a scripted-expert episode, part-way through, so that the arm and the
target are both in view.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from PIL import Image, ImageDraw

from .. import naming
from .env import TagClutterEnv
from .expert import ScriptedExpert
from .tasks import CAMERAS, SUITES, TASKS

COLUMNS = ("original", "erased", "background", "target_mask")


def expert_frame(task: str, seed: int, size: int, fraction: float) -> tuple[dict, str]:
    env = TagClutterEnv(task=task, num_distractors=4, image_size=size, erased=True, background=True, target_mask=True)
    obs, _ = env.reset(seed=seed)
    expert = ScriptedExpert(env, noise_std=0.0, seed=seed)
    frames = [obs]
    for _ in range(env.episode_length):
        _, action = expert.act()
        obs, _, terminated, _, _ = env.step(action)
        frames.append(obs)
        if terminated:
            break
    instruction = env.task_description
    env.close()
    return frames[int(fraction * (len(frames) - 1))]["pixels"], instruction


def grid(pixels: dict, title: str, scale: int = 2) -> Image.Image:
    size = pixels["front"].shape[0] * scale
    pad, head = 4, 18
    img = Image.new("RGB", (len(COLUMNS) * (size + pad) + pad + 44, len(CAMERAS) * (size + pad) + 2 * head), "white")
    draw = ImageDraw.Draw(img)
    draw.text((pad, 2), title, fill="black")
    for j, col in enumerate(COLUMNS):
        draw.text((44 + pad + j * (size + pad), head + 2), col, fill="black")
    for i, cam in enumerate(CAMERAS):
        y = 2 * head + i * (size + pad)
        draw.text((pad, y + size // 2), cam, fill="black")
        for j, col in enumerate(COLUMNS):
            key = cam if col == "original" else naming.stream_key(cam, col)
            tile = Image.fromarray(pixels[key]).resize((size, size), Image.NEAREST)
            img.paste(tile, (44 + pad + j * (size + pad), y))
    return img


def perturbation_strip(task: str, seed: int, size: int, scale: int = 2) -> Image.Image:
    """The front camera at reset for one seed under each perturbation suite."""
    names = ("none", *SUITES)
    tiles = []
    for name in names:
        env = TagClutterEnv(task=task, num_distractors=4, image_size=size, perturbation=name)
        obs, _ = env.reset(seed=seed)
        tiles.append(Image.fromarray(obs["pixels"]["front"]).resize((size * scale, size * scale), Image.NEAREST))
        env.close()
    pad, head, side = 4, 16, size * scale
    img = Image.new("RGB", (len(names) * (side + pad) + pad, side + head + pad), "white")
    draw = ImageDraw.Draw(img)
    for j, (name, tile) in enumerate(zip(names, tiles, strict=True)):
        draw.text((pad + j * (side + pad), 2), name, fill="black")
        img.paste(tile, (pad + j * (side + pad), head))
    return img


def save_background(task: str, camera: str, size: int, seed: int, out: Path) -> Path:
    """The static background (every movable object and the robot hidden) of ``camera`` at reset."""
    if camera not in CAMERAS:
        raise ValueError(f"camera {camera!r} is not one of {list(CAMERAS)}; fix --camera.")
    env = TagClutterEnv(task=task, image_size=size, background=True, stream_cameras=[camera])
    obs, _ = env.reset(seed=seed)
    env.close()
    out.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(obs["pixels"][naming.stream_key(camera, naming.Stream.BACKGROUND)]).save(out)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description="tag_clutter pictures for the docs")
    ap.add_argument("--out", default="docs/images")
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--background", choices=sorted(TASKS), help="save this task's background PNG to --out")
    ap.add_argument("--camera", default="front", help="with --background: the camera")
    args = ap.parse_args()
    if args.background:
        print(save_background(args.background, args.camera, args.size, args.seed, Path(args.out)))
        return
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for task in TASKS:
        fraction = 0.5 if task.startswith("reach") else 0.45
        pixels, instruction = expert_frame(task, args.seed, args.size, fraction)
        path = out / f"tag_clutter_{task}.png"
        grid(pixels, f'{task}: "{instruction}"').save(path)
        print(path)
    path = out / "tag_clutter_perturbations.png"
    perturbation_strip("pick_place", args.seed, args.size).save(path)
    print(path)


if __name__ == "__main__":
    main()
