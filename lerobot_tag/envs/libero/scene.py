"""Which geoms a LIBERO scene's streams hide, and rendering with them hidden (robosuite's own renderer).

Hiding moves a geom to group 5, which robosuite's render options never draw (``vopt.geomgroup`` is
``[0, 1, 1, 0, 0, 0]``), and restores its group after the render: the image is the scene rendered without
those geoms, pixel for pixel what a render with them moved out of view gives. LIBERO's lights cast no
shadows, so the image differs from the camera's where the hidden geoms were drawn and, in a scene with a
reflective box or plane (libero_spatial's and libero_goal's stove base, reflectance 0.5), where that surface
mirrored them. Renders read ``sim.data`` as robosuite left it (no ``mj_forward``), through robosuite's own
render context and image convention, so an unhidden render is pixel for pixel the image robosuite's camera
sensor would take at that moment.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import mujoco
import numpy as np

from ...naming import Stream, stream_key

HIDDEN_GROUP = 5
PEDESTAL_PREFIX = "mount"  # robosuite's robot mount (the pedestal) stays in the background


def _body_name(model: mujoco.MjModel, body: int) -> str:
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body) or ""


def subtree_bodies(model: mujoco.MjModel, root: int) -> np.ndarray:
    """``root`` and every body below it (MuJoCo orders bodies so that a parent precedes its children)."""
    inside = np.zeros(model.nbody, dtype=bool)
    inside[root] = True
    for b in range(root + 1, model.nbody):
        inside[b] = inside[model.body_parentid[b]]
    return np.flatnonzero(inside)


def geoms_of_bodies(model: mujoco.MjModel, bodies: Iterable[int]) -> np.ndarray:
    return np.flatnonzero(np.isin(model.geom_bodyid, np.fromiter(bodies, dtype=int)))


def object_geoms(model: mujoco.MjModel, root_body: int) -> np.ndarray:
    return geoms_of_bodies(model, subtree_bodies(model, root_body))


def robot_geoms(model: mujoco.MjModel, root_body: int) -> np.ndarray:
    """The arm and gripper under ``root_body``, without the pedestal (bodies whose name holds ``mount``)."""
    bodies = [b for b in subtree_bodies(model, root_body) if PEDESTAL_PREFIX not in _body_name(model, b)]
    return geoms_of_bodies(model, bodies)


def resolve_name(name: str, names: Iterable[str]) -> str | None:
    """``name`` itself, or the longest of ``names`` that ``name`` is a region of (``basket_1_contain_region``
    -> ``basket_1``)."""
    names = list(names)
    if name in names:
        return name
    owners = [n for n in names if name.startswith(f"{n}_")]
    return max(owners, key=len) if owners else None


def goal_targets(goal_state: Sequence[Sequence[str]], objects: Iterable[str], fixtures: Iterable[str]) -> list[str]:
    """The objects the task moves: per goal predicate, its first argument that is a movable bddl object.

    ``(In alphabet_soup_1 basket_1_contain_region)`` -> ``alphabet_soup_1``; a two-object goal (``put both
    ...``) gives both, in goal order. A goal that moves nothing (``Open``, ``Close``, ``Turnon`` alone) gives the
    fixture its first predicate acts on (``wooden_cabinet_1_middle_region`` -> ``wooden_cabinet_1``).
    """
    objects, fixtures = list(objects), list(fixtures)
    targets: list[str] = []
    for predicate in goal_state:
        for arg in predicate[1:]:
            if arg in objects:
                if arg not in targets:
                    targets.append(arg)
                break
    if targets:
        return targets
    for predicate in goal_state:
        for arg in predicate[1:]:
            owner = resolve_name(arg, objects + fixtures)
            if owner is not None:
                return [owner]
    return []


class SceneRenderer:
    """Renders a camera of a robosuite sim as its observation is rendered, optionally with geoms hidden."""

    def __init__(self, robosuite_env, width: int, height: int, flip_rows: bool):
        self.env = robosuite_env  # a hard reset replaces its sim: read it at each render
        self.width, self.height = width, height
        self.rows = slice(None, None, -1) if flip_rows else slice(None)

    @property
    def sim(self):
        return self.env.sim

    @property
    def model(self) -> mujoco.MjModel:
        return self.sim.model._model

    def rgb(self, camera: str, hidden: np.ndarray | None = None) -> np.ndarray:
        model = self.model
        saved = None
        if hidden is not None and len(hidden):
            saved = model.geom_group[hidden].copy()
            model.geom_group[hidden] = HIDDEN_GROUP
        try:
            img = self.sim.render(camera_name=camera, width=self.width, height=self.height)
        finally:
            if saved is not None:
                model.geom_group[hidden] = saved
        return np.ascontiguousarray(img[self.rows])

    def geom_ids(self, camera: str) -> np.ndarray:
        """(H, W) id of the geom drawn at each pixel, -1 where none (MuJoCo's segmentation render)."""
        seg = self.sim.render(camera_name=camera, width=self.width, height=self.height, segmentation=True)
        seg = np.asarray(seg)[self.rows]
        return np.where(seg[..., 0] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 1], -1)

    def mask(self, camera: str, geoms: np.ndarray) -> np.ndarray:
        """uint8 0/255, three channels, where a geom of ``geoms`` is drawn."""
        m = np.isin(self.geom_ids(camera), geoms).astype(np.uint8) * 255
        return np.repeat(m[..., None], 3, axis=2)

    def moving(self, camera: str) -> bool:
        """Whether ``camera`` hangs on a body other than the world (a wrist camera): its background changes."""
        model = self.model
        return bool(model.cam_bodyid[model.camera(camera).id] != 0)

    def streams(
        self,
        camera: str,
        key: str,
        streams: Iterable[Stream],
        hidden: Mapping[Stream, np.ndarray],
        backgrounds: dict[str, np.ndarray],
        new_episode: bool,
    ) -> dict[str, np.ndarray]:
        """The ``streams`` of ``camera`` (LeRobot name ``key``), by their observation keys, in ``Stream`` order.

        The background is rendered at a new episode, or at every call for a moving camera, and kept in
        ``backgrounds`` meanwhile (one render per episode for a fixed camera)."""
        out = {}
        for stream in (s for s in Stream if s in set(streams)):
            if stream is Stream.BACKGROUND:
                if new_episode or key not in backgrounds or self.moving(camera):
                    backgrounds[key] = self.rgb(camera, hidden[stream])
                out[stream_key(key, stream)] = backgrounds[key].copy()
            elif stream is Stream.ERASED:
                out[stream_key(key, stream)] = self.rgb(camera, hidden[stream])
            else:
                out[stream_key(key, stream)] = self.mask(camera, hidden[stream])
        return out
