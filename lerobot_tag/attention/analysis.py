"""One scene's attention shares: the plain chunk (w = 1) and the guided chunk's cond and uncond halves.

Both chunks start from the same noise. Maps are averaged over all Euler steps and all expert layers
by default (``all``): the chunk is the integral of every step's velocity, and each step reads the
image through its own attention, so no single step stands for the chunk. The first step (``step0``)
is kept too: there ``x_t`` is the shared noise, so its cond map is the same at every guidance scale,
and per-layer and per-step shares show where the averaged number comes from.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
from torch import Tensor

from .. import naming
from .capture import ActionAttention, capture_chunk, layout_for
from .scene import Scene
from .share import chance, covered_patches, object_shares

BRANCHES = ("plain", "cond", "uncond")  # w = 1; the guided chunk's real-image and uncond-image halves


def camera_maps(att: ActionAttention, weights: Tensor, camera: str, sample: int = 0) -> Tensor:
    """(steps, layers, B, actions, keys) -> (steps, layers, patches) of one sample: mean over the action tokens."""
    return att.patches(weights[:, :, sample], camera).mean(dim=2)


def summarize(
    maps: Tensor, weights: Tensor, att: ActionAttention, target: Tensor, distractors: list[Tensor], sample: int = 0
) -> dict:
    """Shares of one branch's maps (steps, layers, patches) and where its attention goes among the keys."""

    def shares(m: Tensor) -> dict:
        return object_shares(m, target, distractors)

    mass = {
        naming.camera_name(k): float(weights[:, :, sample, :, s].sum(-1).mean()) for k, s in att.layout.cameras.items()
    }
    return {
        "all": shares(maps.mean(dim=(0, 1))),
        "step0": shares(maps[0].mean(dim=0)),
        "per_layer": [shares(maps[:, layer].mean(dim=0))["target"] for layer in range(maps.shape[1])],
        "per_step": [shares(maps[s].mean(dim=0))["target"] for s in range(maps.shape[0])],
        "key_mass": mass,  # the fraction of the action tokens' whole attention that each camera's patches get
        "map": maps.mean(dim=(0, 1)).tolist(),
        "map_per_layer": maps.mean(dim=0).tolist(),
    }


def uncond_image(policy, scene: Scene, uncond_mode: str, camera: str = "front") -> np.ndarray:
    """The uncond image the policy makes for ``scene``'s camera in ``uncond_mode``, (H, W, 3) uint8."""
    cfg = policy.config
    saved = cfg.uncond_mode
    try:
        cfg.uncond_mode = uncond_mode
        image = policy._uncond_source(scene.observation, naming.camera_key(camera))  # noqa: SLF001
    finally:
        cfg.uncond_mode = saved
    return (image[0].permute(1, 2, 0).clamp(0, 1) * 255).round().to(torch.uint8).numpy()


def scene_images(policy, scene: Scene, uncond_mode: str, camera: str = "front") -> dict:
    """What the figures draw: the camera, its uncond image and the object masks."""
    return {
        "image": scene.image,
        "uncond_image": uncond_image(policy, scene, uncond_mode, camera),
        "target_mask": scene.target_mask,
        "distractor_masks": np.stack(scene.distractor_masks)
        if scene.distractor_masks
        else np.zeros((0, *scene.target_mask.shape), dtype=bool),
    }


def scene_noise(policy, seed: int) -> Tensor:
    g = torch.Generator().manual_seed(seed)
    cfg = policy.config
    return torch.randn(1, cfg.chunk_size, cfg.max_action_dim, generator=g)


def stack_observations(observations: list[dict]) -> dict:
    """Raw observations of batch 1 as one batch: tensors concatenated, lists (the task) joined."""
    return {
        k: torch.cat([o[k] for o in observations])
        if torch.is_tensor(observations[0][k])
        else [x for o in observations for x in o[k]]
        for k in observations[0]
    }


def analyze_scenes(
    policy,
    preprocess: Callable[[dict], dict],
    scenes: list[Scene],
    guidance_scale: float,
    uncond_mode: str,
    camera: str = "front",
    min_fraction: float = 0.0,
    noise_seed: int = 0,
) -> list[dict]:
    """The plain and the guided chunk of each scene's first observation with their attention shares.

    The scenes run as one batch (several times cheaper per scene on a CPU than one at a time); each
    scene's noise depends on its own seed only. The policy's guidance settings are restored afterwards.
    """
    cfg = policy.config
    saved = (cfg.guidance_scale, cfg.uncond_mode)
    noise = torch.cat([scene_noise(policy, noise_seed + s.reset_seed) for s in scenes]).to(cfg.device)
    observation = stack_observations([s.observation for s in scenes])
    runs: dict[str, tuple[Tensor, ActionAttention]] = {}
    try:
        for name, w in (("plain", 1.0), ("guided", guidance_scale)):
            cfg.guidance_scale, cfg.uncond_mode = w, uncond_mode
            runs[name] = capture_chunk(policy, preprocess(dict(observation)), noise=noise)
    finally:
        cfg.guidance_scale, cfg.uncond_mode = saved
        policy.reset()

    layout = layout_for(policy)
    plain, guided = runs["plain"][1], runs["guided"][1]
    weights = {"plain": plain.cond(), "cond": guided.cond(), "uncond": guided.uncond()}
    atts = {"plain": plain, "cond": guided, "uncond": guided}
    grid = plain.layout.grid
    change = (runs["guided"][0] - runs["plain"][0]).flatten(1).norm(dim=1)
    results = []
    for i, scene in enumerate(scenes):
        masks = torch.from_numpy(np.stack([scene.target_mask, *scene.distractor_masks]))
        covered = covered_patches(layout.to_model_frame(policy, masks), grid, min_fraction)
        target, distractors = covered[0], list(covered[1:])
        out = {
            "setting": scene.setting,
            "reset_seed": scene.reset_seed,
            "episode_seed": scene.episode_seed,
            "instruction": scene.instruction,
            "distractor_names": scene.distractor_names,
            "guidance_scale": guidance_scale,
            "uncond_mode": uncond_mode,
            "grid": list(grid),
            "min_fraction": min_fraction,
            "covered": {
                "target": target.nonzero().flatten().tolist(),
                "distractors": [d.nonzero().flatten().tolist() for d in distractors],
            },
            "chance": {"target": chance(target), "distractors": [chance(d) for d in distractors]},
            "chunk_change": float(change[i]),  # L2 of guided - plain chunk (normalized action space, padded dims 0)
        }
        for branch in BRANCHES:
            w = weights[branch]
            out[branch] = (
                None
                if w is None
                else summarize(camera_maps(atts[branch], w, camera, i), w, atts[branch], target, distractors, i)
            )
        results.append(out)
    return results


def analyze_scene(
    policy,
    preprocess: Callable[[dict], dict],
    scene: Scene,
    guidance_scale: float,
    uncond_mode: str,
    camera: str = "front",
    min_fraction: float = 0.0,
    noise_seed: int = 0,
) -> dict:
    """:func:`analyze_scenes` of one scene."""
    return analyze_scenes(policy, preprocess, [scene], guidance_scale, uncond_mode, camera, min_fraction, noise_seed)[0]
