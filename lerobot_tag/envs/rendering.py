"""Offscreen rendering for tag_clutter, with one OpenGL and MuJoCo render context per process and scene layout.

``mujoco.Renderer`` builds an ``MjrContext`` per instance, which uploads the scene's textures and meshes: about
0.5 s on a software OpenGL. A vector env of 50 scenes (``lerobot-eval --eval.batch_size=50``) paid that 50 times per
evaluation, a quarter of a 100-episode cell here. Scenes compiled from the same XML have the same textures, meshes and
material-texture bindings; what an episode changes (colours, block sizes, materials, camera, lights) is in the model
and is read into each scene's own ``MjvScene`` at every update. So scenes of one layout share a context and keep
every pixel (tests/envs/test_rendering.py compares them with ``mujoco.Renderer``). A shared context serves one
thread: lerobot-eval's sync vector env steps its scenes in one, and async envs are processes, each with its own.
"""

from __future__ import annotations

import mujoco
import numpy as np

# (layout key, width, height) -> (GL context or None, MjrContext); one per process: async envs each have their own.
_CONTEXTS: dict[tuple, tuple[object | None, mujoco.MjrContext]] = {}


def _shared_context(key: tuple, model: mujoco.MjModel, width: int, height: int):
    if (key, width, height) not in _CONTEXTS:
        from mujoco.rendering.classic import gl_context

        gl = gl_context.GLContext(width, height) if gl_context.GLContext is not None else None
        if gl is not None:
            gl.make_current()
        context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, context)
        _CONTEXTS[(key, width, height)] = (gl, context)
    return _CONTEXTS[(key, width, height)]


def free_shared_contexts() -> None:
    """Free every shared context of this process (its textures and GL buffers); a renderer made before builds a
    new one when it renders again. For a long-lived process that is done with tag_clutter, and for timing a cold
    start."""
    for gl, context in _CONTEXTS.values():
        if gl is not None:
            gl.make_current()
        context.free()
        if gl is not None:
            gl.free()
    _CONTEXTS.clear()


class SharedContextRenderer:
    """Renders one model's scenes (RGB or geom segmentation) through its layout's shared context.

    ``layout`` must name what the model was compiled from (its XML): two models with one layout share the
    context's textures and meshes."""

    def __init__(self, model: mujoco.MjModel, layout: tuple, size: int, max_geom: int = 1000):
        self.model, self.size = model, size
        self.scene = mujoco.MjvScene(model, maxgeom=max_geom)
        self.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0  # shadows and reflections cost 10x in software
        self.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        self.option = mujoco.MjvOption()
        self.rect = mujoco.MjrRect(0, 0, size, size)
        self._layout = layout
        self._gl, self._context = _shared_context(layout, model, size, size)

    def _camera(self, name: str) -> mujoco.MjvCamera:
        cam_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, name)
        if cam_id < 0:
            raise ValueError(f"The camera {name!r} does not exist in this scene.")
        cam = mujoco.MjvCamera()
        cam.type, cam.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, cam_id
        return cam

    def render(self, data: mujoco.MjData, camera: str, segmentation: bool = False) -> np.ndarray:
        """(H, W, 3) uint8 RGB, or with ``segmentation`` (H, W, 2) int32 (object id, object type), -1 where none:
        what ``mujoco.Renderer`` returns for the same scene."""
        mujoco.mjv_updateScene(
            self.model, data, self.option, None, self._camera(camera), mujoco.mjtCatBit.mjCAT_ALL.value, self.scene
        )
        flags = self.scene.flags.copy()
        if segmentation:
            self.scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 1
            self.scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
        # looked up again: a freed context (free_shared_contexts) is built anew, a live one is a dict hit
        self._gl, self._context = _shared_context(self._layout, self.model, self.size, self.size)
        try:
            if self._gl is not None:
                self._gl.make_current()
            mujoco.mjr_render(self.rect, self.scene, self._context)
            rgb = np.empty((self.size, self.size, 3), dtype=np.uint8)
            mujoco.mjr_readPixels(rgb, None, self.rect, self._context)
        finally:
            np.copyto(self.scene.flags, flags)
        if self._gl is not None:  # EGL and OSMesa read bottom-up
            rgb = np.flipud(rgb)
        return self._segment(rgb) if segmentation else rgb.copy()

    def _segment(self, rgb: np.ndarray) -> np.ndarray:
        """Segment colours to (object id, object type) through the scene's geoms; segment 0 is the background."""
        seg = rgb.astype(np.uint32)
        ids = seg[..., 0] + seg[..., 1] * (1 << 8) + seg[..., 2] * (1 << 16)
        lookup = np.full((self.scene.ngeom + 1, 2), -1, dtype=np.int32)
        for g in self.scene.geoms[: self.scene.ngeom]:
            if g.segid != -1:
                lookup[g.segid + 1] = (g.objid, g.objtype)
        return lookup[ids]
