"""A tag_clutter scene as the policy sees it at an episode's first step, with exact object masks.

An experiment setting name (``d6``, ``near``, ``lookalike+d6``; :func:`lerobot_tag.envs.settings.parse_setting`)
and a reset seed give the same scene as ``lerobot-eval --seed=<first seed>`` gives that episode (the
env derives its episode seed from the reset seed, which the cell JSONs record). The target's mask is
the env's own ``<cam>_target_mask`` stream; the distractors' come from one MuJoCo segmentation render
of the same camera, so occluded pixels are excluded for both.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from lerobot.envs.utils import preprocess_observation

from .. import naming
from ..envs.env import TagClutterEnv
from ..envs.settings import Setting, parse_setting


@dataclass
class Scene:
    setting: str
    reset_seed: int
    episode_seed: int
    instruction: str
    observation: dict  # LeRobot's raw observation at batch 1 (before the policy's preprocessor), with "task"
    image: np.ndarray  # (H, W, 3) uint8: the camera
    background: np.ndarray  # the camera's background stream (the uncond image of uncond_mode=background)
    erased: np.ndarray  # the camera's target-erased stream
    target_mask: np.ndarray  # (H, W) bool
    distractor_masks: list[np.ndarray]  # layout order (the env's objects 1..n)
    distractor_names: list[str]


class SceneMaker:
    """One env for a setting; :meth:`scene` resets it to a seed. Close it (or use ``with``) when done.

    ``setting`` is an experiment setting name or a :class:`~lerobot_tag.experiment.plan.Setting`
    (e.g. the demo's task and distractor count).
    """

    def __init__(self, setting: str | Setting, image_size: int = 64, camera: str = "front"):
        spec = parse_setting(setting) if isinstance(setting, str) else setting
        self.setting, self.camera = spec.name, naming.camera_name(camera)
        self.env = TagClutterEnv(
            task=spec.task,
            num_distractors=spec.num_distractors,
            image_size=image_size,
            perturbation=spec.perturbation,
            erased=True,
            background=True,
            target_mask=True,
            stream_cameras=(self.camera,),
        )

    @staticmethod
    def observation(env: TagClutterEnv, obs: dict) -> dict:
        """An env observation as LeRobot's raw policy input at batch 1, with its instruction."""
        raw = preprocess_observation(obs)
        raw["task"] = [env.task_description]
        return raw

    def scene(self, seed: int) -> Scene:
        env, cam = self.env, self.camera
        obs, _ = env.reset(seed=seed)
        pixels = obs["pixels"]
        seg = env.segmentation(cam)
        geoms = env.ids.object_geoms
        raw = self.observation(env, obs)
        return Scene(
            setting=self.setting,
            reset_seed=seed,
            episode_seed=int(env._episode_seed),  # noqa: SLF001
            instruction=env.task_description,
            observation=raw,
            image=pixels[cam],
            background=pixels[naming.background_key(cam)],
            erased=pixels[naming.erased_key(cam)],
            target_mask=pixels[naming.target_mask_key(cam)][..., 0] > 127,
            distractor_masks=[seg == int(g) for g in geoms[1:]],
            distractor_names=[o.phrase for o in env.layout.objects[1:]],
        )

    def close(self) -> None:
        self.env.close()

    def __enter__(self) -> SceneMaker:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def project_to_pixels(env: TagClutterEnv, points: np.ndarray, camera: str = "front") -> np.ndarray:
    """World points (N, 3) -> (N, 2) pixel (column, row) in ``camera``'s rendered image (row 0 at the top)."""
    cam = mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_CAMERA, naming.camera_name(camera))
    rot = env.data.cam_xmat[cam].reshape(3, 3)  # columns: the camera's x (right), y (up), z (backwards)
    local = (np.asarray(points, dtype=np.float64) - env.data.cam_xpos[cam]) @ rot
    h = w = env.image_size
    f = (h / 2) / np.tan(np.deg2rad(env.model.cam_fovy[cam]) / 2)
    depth = -local[:, 2]
    return np.stack([w / 2 + f * local[:, 0] / depth, h / 2 - f * local[:, 1] / depth], axis=1)
