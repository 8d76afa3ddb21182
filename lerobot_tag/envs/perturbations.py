"""Perturbation suites in the spirit of LIBERO-Plus, each seeded by the episode.

A perturbation edits the compiled model at reset (camera pose, lights, table look) or the
sampled layout, or adds sensor noise to every rendered frame. Nothing here depends on anything
but the episode's generator, so a seed reproduces an episode with its perturbation exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .scene import FRONT_FOVY, FRONT_LOOKAT, FRONT_POS, SceneIds, lookat_xyaxes
from .tasks import LAYOUT_SPREAD, PERTURBATIONS, SUITES, parse_perturbation  # noqa: F401  (re-exported)


def _xyaxes_to_quat(xyaxes: np.ndarray) -> np.ndarray:
    x, y = xyaxes[:3], xyaxes[3:]
    z = np.cross(x, y)
    mat = np.stack([x, y, z], axis=1).reshape(-1)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, mat)
    return quat


@dataclass
class Defaults:
    """The model values a perturbation changes, captured once so each reset starts from them."""

    cam_pos: np.ndarray
    cam_quat: np.ndarray
    cam_fovy: np.ndarray
    light_diffuse: np.ndarray
    light_ambient: np.ndarray
    light_dir: np.ndarray
    headlight_diffuse: np.ndarray
    headlight_ambient: np.ndarray
    table_rgba: np.ndarray
    floor_rgba: np.ndarray
    table_matid: int
    floor_matid: int

    @classmethod
    def capture(cls, model: mujoco.MjModel, ids: SceneIds) -> Defaults:
        return cls(
            cam_pos=model.cam_pos.copy(),
            cam_quat=model.cam_quat.copy(),
            cam_fovy=model.cam_fovy.copy(),
            light_diffuse=model.light_diffuse.copy(),
            light_ambient=model.light_ambient.copy(),
            light_dir=model.light_dir.copy(),
            headlight_diffuse=model.vis.headlight.diffuse.copy(),
            headlight_ambient=model.vis.headlight.ambient.copy(),
            table_rgba=model.mat_rgba[model.geom_matid[ids.table_geom]].copy(),
            floor_rgba=model.mat_rgba[model.geom_matid[ids.floor_geom]].copy(),
            table_matid=int(model.geom_matid[ids.table_geom]),
            floor_matid=int(model.geom_matid[ids.floor_geom]),
        )

    def restore(self, model: mujoco.MjModel, ids: SceneIds) -> None:
        model.cam_pos[:] = self.cam_pos
        model.cam_quat[:] = self.cam_quat
        model.cam_fovy[:] = self.cam_fovy
        model.light_diffuse[:] = self.light_diffuse
        model.light_ambient[:] = self.light_ambient
        model.light_dir[:] = self.light_dir
        model.vis.headlight.diffuse[:] = self.headlight_diffuse
        model.vis.headlight.ambient[:] = self.headlight_ambient
        model.geom_matid[ids.table_geom] = self.table_matid
        model.mat_rgba[self.table_matid] = self.table_rgba
        model.mat_rgba[self.floor_matid] = self.floor_rgba


def apply_model_perturbations(
    model: mujoco.MjModel,
    ids: SceneIds,
    defaults: Defaults,
    suites: frozenset[str],
    strength: float,
    rng: np.random.Generator,
) -> dict[str, float]:
    """Restore the defaults, then apply the model-level suites; returns what was drawn (for logs)."""
    defaults.restore(model, ids)
    drawn: dict[str, float] = {}
    # Draw every suite's numbers whether or not it is active, so enabling one suite never
    # changes what another draws for the same seed.
    cam_shift = rng.uniform(-1, 1, size=3) * np.array([0.12, 0.15, 0.12]) * strength
    look_shift = rng.uniform(-1, 1, size=3) * np.array([0.05, 0.08, 0.03]) * strength
    fovy_shift = rng.uniform(-1, 1) * 5.0 * strength
    light_gain = float(np.exp(rng.uniform(-0.9, 0.6) * strength))
    light_tint = 1.0 + rng.uniform(-0.2, 0.2, size=3) * strength
    light_tilt = rng.uniform(-0.7, 0.7, size=2) * strength
    table_rgb = rng.uniform(0.15, 0.9, size=3)
    floor_rgb = rng.uniform(0.1, 0.6, size=3)
    table_checker = bool(rng.random() < 0.5)
    if "camera" in suites:
        cam = ids.cameras["front"]
        pos = FRONT_POS + cam_shift
        model.cam_pos[cam] = pos
        model.cam_quat[cam] = _xyaxes_to_quat(lookat_xyaxes(pos, FRONT_LOOKAT + look_shift))
        model.cam_fovy[cam] = FRONT_FOVY + fovy_shift
        drawn.update(
            cam_dx=cam_shift[0], cam_dy=cam_shift[1], cam_dz=cam_shift[2], fovy=FRONT_FOVY + fovy_shift
        )
    if "lighting" in suites:
        model.light_diffuse[:] = np.clip(defaults.light_diffuse * light_gain * light_tint, 0, 1)
        model.light_ambient[:] = np.clip(defaults.light_ambient * light_gain * light_tint, 0, 1)
        d = defaults.light_dir.copy()
        d[:, :2] += light_tilt
        model.light_dir[:] = d / np.linalg.norm(d, axis=1, keepdims=True)
        model.vis.headlight.diffuse[:] = np.clip(defaults.headlight_diffuse * light_gain * light_tint, 0, 1)
        model.vis.headlight.ambient[:] = np.clip(defaults.headlight_ambient * light_gain, 0, 1)
        drawn.update(light_gain=light_gain)
    if "texture" in suites:
        mat = defaults.table_matid
        if table_checker:
            mat = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MATERIAL, "tag_table_checker_mat")
            model.geom_matid[ids.table_geom] = mat
        model.mat_rgba[mat, :3] = table_rgb
        model.mat_rgba[defaults.floor_matid, :3] = floor_rgb
        drawn.update(table_checker=float(table_checker))
    return drawn


def sensor_noise(rng: np.random.Generator, shape: tuple[int, ...], strength: float) -> np.ndarray:
    """Gaussian pixel noise (int16), added identically to a camera's frame and its erased twin,
    so that the erased image still differs from the original only on the target."""
    sigma = 6.0 * strength
    return np.rint(rng.normal(0.0, sigma, size=shape)).astype(np.int16)


def add_noise(img: np.ndarray, noise: np.ndarray) -> np.ndarray:
    return np.clip(img.astype(np.int16) + noise, 0, 255).astype(np.uint8)
