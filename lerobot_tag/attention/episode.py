"""One episode rolled out in-process per guidance scale, and the demo's attention figure.

The demo's evaluation runs in ``lerobot-eval`` subprocesses, which keep no trajectories; here the first
evaluation episode (same env options and seed) is rolled out once unguided and once guided, from the
same torch seed, with the policy's own processors, recording the grip point after every step. It is an
illustration beside the demo's table, not part of its numbers: lerobot-eval draws its noise elsewhere.
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch

from ..envs.settings import Setting
from .analysis import analyze_scene, scene_images
from .scene import SceneMaker, project_to_pixels


def rollout(
    policy, preprocess, postprocess, maker: SceneMaker, seed: int, guidance_scale: float, torch_seed: int = 0
) -> dict:
    """The episode of reset ``seed`` at ``guidance_scale``: grip points (steps + 1, 3), success, wrong object."""
    env, cfg = maker.env, policy.config
    saved = cfg.guidance_scale
    cfg.guidance_scale = guidance_scale
    try:
        obs, info = env.reset(seed=seed)
        policy.reset()
        torch.manual_seed(torch_seed)
        path = [env.grip_pos()]
        for _ in range(env.episode_length):
            action = postprocess(policy.select_action(preprocess(maker.observation(env, obs))))
            obs, _, terminated, truncated, info = env.step(action[0].cpu().numpy())
            path.append(env.grip_pos())
            if terminated or truncated:
                break
    finally:
        cfg.guidance_scale = saved
        policy.reset()
    return {"path": np.array(path), "is_success": bool(info["is_success"]), "wrong_object": bool(info["wrong_object"])}


def _outcome(r: dict) -> str:
    return "success" if r["is_success"] else ("wrong object" if r["wrong_object"] else "failure")


@contextmanager
def one_torch_thread():
    """One intra-op thread for the duration: the tiny model's matmuls are too small to gain from more, and
    beside other busy processes (lerobot-eval, training) OpenMP's thread synchronisation made each one
    about 50x slower on this project's 2-core machine."""
    saved = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(saved)


def demo_attention(
    policy_path: str | Path,
    task: str,
    num_distractors: int,
    image_size: int,
    seed: int,
    guidance_scale: float,
    uncond_mode: str,
    out_path: Path,
) -> Path:
    """The demo's figure for reset ``seed``: camera, uncond image, cond and uncond attention of the first
    observation, and the guided and unguided end-effector paths over the camera image."""
    from lerobot.configs import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    from .figure import demo_figure

    policy_path = str(policy_path)
    with one_torch_thread():
        policy = get_policy_class(PreTrainedConfig.from_pretrained(policy_path).type).from_pretrained(policy_path)
        policy.config.uncond_mode = uncond_mode
        pre, post = make_pre_post_processors(policy.config, pretrained_path=policy_path)
        setting = Setting(name=f"{task}, {num_distractors} distractors", task=task, num_distractors=num_distractors)
        with SceneMaker(setting, image_size) as maker:
            scene = maker.scene(seed)
            result = analyze_scene(policy, pre, scene, guidance_scale, uncond_mode)
            images = scene_images(policy, scene, uncond_mode)
            runs = {w: rollout(policy, pre, post, maker, seed, w) for w in (1.0, guidance_scale)}
            paths = {f"w = {w:g}: {_outcome(r)}": project_to_pixels(maker.env, r["path"]) for w, r in runs.items()}
    return demo_figure(result, images, paths, out_path, uncond_label=uncond_mode)
