"""What a hidden-geom stream may differ from its camera in, and an independent render to check it against.

A stream is the scene rendered without some geoms. It differs from the camera where those geoms were drawn
(give or take a pixel: multisampled edges) and, in a scene with a reflective surface, where that surface
mirrored them: MuJoCo draws reflections on boxes and planes whose material has ``reflectance > 0``
(libero_spatial's and libero_goal's stove base, 0.5), and a hidden object or robot vanishes from those too.
"""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.ndimage import binary_dilation

SQUARE = np.ones((3, 3), dtype=bool)  # one-pixel dilation, diagonals included (multisampled edges)
FAR = np.array([0.0, 0.0, -1e6])  # beyond any camera's far plane, and so is its mirror image


def mirror_geoms(model: mujoco.MjModel) -> np.ndarray:
    """Geoms MuJoCo renders reflections on: boxes and planes with a reflective material."""
    has_material = model.geom_matid >= 0
    reflectance = np.where(has_material, model.mat_reflectance[np.maximum(model.geom_matid, 0)], 0.0)
    shape = np.isin(model.geom_type, [mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_PLANE])
    return np.flatnonzero(has_material & shape & (reflectance > 0))


def may_differ(seg: np.ndarray, hidden: np.ndarray, model: mujoco.MjModel) -> np.ndarray:
    """(H, W) where a stream hiding ``hidden`` may differ from the camera, given the camera's segmentation
    ``seg`` (geom ids): the hidden geoms and every reflective surface, each dilated by one pixel."""
    return binary_dilation(np.isin(seg, hidden), SQUARE) | binary_dilation(np.isin(seg, mirror_geoms(model)), SQUARE)


def render_moved_away(scene, camera: str, geoms: np.ndarray) -> np.ndarray:
    """``camera`` rendered with ``geoms`` placed far out of view instead of hidden (the renderer draws a geom
    where ``MjData.geom_xpos`` says; nothing is recomputed), then put back."""
    data = scene.sim.data._data
    saved = data.geom_xpos[geoms].copy()
    data.geom_xpos[geoms] = FAR
    try:
        return scene.rgb(camera)
    finally:
        data.geom_xpos[geoms] = saved


def mirror_pixels(scene, camera: str) -> np.ndarray:
    """(H, W) where ``camera`` sees a reflective surface with nothing in front of it (one segmentation render with
    every other geom hidden): for a fixed camera and fixtures, where any frame of the episode may show a
    reflection."""
    model = scene.model
    mirrors = mirror_geoms(model)
    others = np.setdiff1d(np.arange(model.ngeom), mirrors)
    saved = model.geom_group[others].copy()
    model.geom_group[others] = 5  # robosuite's renders never draw group 5
    try:
        return np.isin(scene.geom_ids(camera), mirrors)
    finally:
        model.geom_group[others] = saved
