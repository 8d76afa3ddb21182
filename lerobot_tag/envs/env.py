"""``TagClutterEnv``: find the instructed block among distractors (reach or pick-and-place).

Observation: ``pixels`` (``front``, ``wrist`` and, when enabled, their ``_erased``,
``_background`` and ``_target_mask`` streams, named by ``lerobot_tag.naming``) and ``agent_pos``
(grip point xyz and finger opening). Action: ``[dx, dy, dz, grip]`` in [-1, 1]: a gripper
displacement of at most ``ACTION_SCALE`` per axis and step through Fetch's mocap weld, and a
finger command (+1 open, -1 closed). The instruction is ``task_description``.

Counterfactual streams are rendered exactly: hiding a geom (alpha 0) with shadows and
multisampling off removes precisely its pixels.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from lerobot.envs.utils import NEW_ROLLOUT_OPTION

from .. import naming
from .inpainted_background import check_background_source, inpaint_background
from .metrics import EpisodeMetrics, StepState
from .perturbations import (
    NOISE_SIGMA,
    CameraPose,
    Defaults,
    Targets,
    add_noise,
    apply_model_perturbations,
    sensor_noise,
)
from .rendering import SharedContextRenderer
from .scene import FRONT_FOVY, FRONT_LOOKAT, FRONT_POS, GRIPPER_QUAT, SceneIds, build_model, set_box_half_size
from .tasks import (
    ACTION_DIM,
    CAMERAS,
    DEFAULT_EPISODE_LENGTH,
    FPS,
    LAYOUT_SHIFT,
    LAYOUT_SPREAD,
    STATE_DIM,
    TABLE_TOP_Z,
    Layout,
    instruction,
    parse_perturbation,
    parse_task,
    sample_layout,
    validate_options,
)

N_SUBSTEPS = 20  # 20 x 2 ms = one 40 ms control step
ACTION_SCALE = 0.015  # m per step at |action| = 1 (0.375 m/s at 25 fps)
FINGER_MAX = 0.05  # per-finger travel (m)
WORKSPACE_LOW = np.array([1.0, 0.35, TABLE_TOP_Z + 0.015])
WORKSPACE_HIGH = np.array([1.62, 1.15, 0.75])
MOCAP_LEASH = 0.05  # the mocap target never runs further than this ahead of the gripper
GRIP_OFFSET_Z = 0.02  # the grip site sits this far below the mocap-welded gripper link
START_POS = np.array([1.08, 0.75, 0.56])
START_JITTER = np.array([0.03, 0.05, 0.02])
BASE_SLIDES = {"robot0:slide0": 0.405, "robot0:slide1": 0.48, "robot0:slide2": 0.0}
STREAMS = tuple(naming.Stream)


def perturbation_targets(model: mujoco.MjModel, ids: SceneIds) -> Targets:
    """What tag_clutter's model suites edit: the front camera, the table (which may swap to the
    checker material) and the floor."""
    return Targets(
        camera=ids.cameras["front"],
        camera_pose=CameraPose(FRONT_POS, FRONT_LOOKAT, FRONT_FOVY),
        table_geoms=np.array([ids.table_geom]),
        floor_geoms=np.array([ids.floor_geom]),
        table_swap_material=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MATERIAL, "tag_table_checker_mat"),
    )


class TagClutterEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": FPS}  # noqa: RUF012  (gymnasium convention)

    def __init__(
        self,
        task: str = "reach",
        num_distractors: int = 3,
        image_size: int = 96,
        erased: bool = False,
        background: bool = False,
        target_mask: bool = False,
        stream_cameras: tuple[str, ...] | list[str] = CAMERAS,
        perturbation: str = "none",
        perturbation_strength: float = 1.0,
        episode_length: int | None = None,
        metrics_path: str | None = None,
        render_mode: str = "rgb_array",
        background_source: str = "render",
    ):
        validate_options(
            task,
            num_distractors,
            image_size,
            stream_cameras,
            perturbation,
            perturbation_strength,
            episode_length,
        )
        check_background_source(background_source)
        self.background_source = background_source
        self.family, self.palette = parse_task(task)
        if render_mode != "rgb_array":
            raise ValueError(f"render_mode={render_mode!r} is unsupported; use 'rgb_array'.")
        self.task = task
        self.num_distractors = num_distractors
        self.image_size = image_size
        self.streams = {
            naming.Stream.ERASED: erased,
            naming.Stream.BACKGROUND: background,
            naming.Stream.TARGET_MASK: target_mask,
        }
        self.stream_cameras = tuple(stream_cameras)
        self.suites = parse_perturbation(perturbation)
        self.perturbation_strength = float(perturbation_strength)
        self.episode_length = episode_length or DEFAULT_EPISODE_LENGTH[self.family]
        self.metrics_path = metrics_path
        self.render_mode = render_mode

        self._layout = (1 + num_distractors, self.family == "pick_place")  # what build_model compiles the XML from
        self.model, self.ids = build_model(*self._layout)
        self.data = mujoco.MjData(self.model)
        self.targets = perturbation_targets(self.model, self.ids)
        self.defaults = Defaults.capture(self.model, self.targets)
        self._renderer: SharedContextRenderer | None = None  # created lazily (inside async workers)
        self._obj_rgba = self.model.geom_rgba[self.ids.object_geoms].copy()
        # geom id -> block index / finger index (-1: neither), for grasped()
        self._block_index = np.full(self.model.ngeom, -1)
        self._block_index[self.ids.object_geoms] = np.arange(len(self.ids.object_geoms))
        self._finger_index = np.full(self.model.ngeom, -1)
        self._finger_index[self.ids.finger_geoms] = np.arange(len(self.ids.finger_geoms))

        h = w = image_size
        img = spaces.Box(0, 255, shape=(h, w, 3), dtype=np.uint8)
        self.pixel_keys = list(CAMERAS) + [
            naming.stream_key(c, s) for c in self.stream_cameras for s in STREAMS if self.streams[s]
        ]
        self.observation_space = spaces.Dict(
            {
                "pixels": spaces.Dict({k: img for k in self.pixel_keys}),
                "agent_pos": spaces.Box(-np.inf, np.inf, shape=(STATE_DIM,), dtype=np.float32),
            }
        )
        self.action_space = spaces.Box(-1.0, 1.0, shape=(ACTION_DIM,), dtype=np.float32)

        self.layout: Layout | None = None
        self.task_description = ""
        self._background: dict[str, np.ndarray] = {}
        self._mocap_target = START_POS.copy()
        self._noise_rng = np.random.default_rng(0)
        self._metrics = EpisodeMetrics(self.family)
        self._steps = 0
        self._episode_seed = 0
        self._perturbation: dict[str, float] = {}  # what this episode's perturbation drew (empty: none)
        self._rollout_start = False
        self._last_front: np.ndarray | None = None

    # ------------------------------------------------------------------ simulation
    def _set_qpos(self, joint: str, value: float) -> None:
        j = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        self.data.qpos[self.model.jnt_qposadr[j]] = value

    def _place_objects(self, layout: Layout) -> None:
        for i, (obj, xy, yaw) in enumerate(zip(layout.objects, layout.positions, layout.yaws, strict=True)):
            g = self.ids.object_geoms[i]
            set_box_half_size(self.model, g, obj.half_size)
            self.model.geom_rgba[g] = (*obj.rgb, 1.0)
            a = self.ids.object_qpos[i]
            self.data.qpos[a : a + 3] = (xy[0], xy[1], TABLE_TOP_Z + obj.half_size)
            self.data.qpos[a + 3 : a + 7] = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
        self._obj_rgba = self.model.geom_rgba[self.ids.object_geoms].copy()
        if layout.zone is not None:
            z = self.model.geom_pos[self.ids.zone_geom]
            self.model.geom_pos[self.ids.zone_geom] = (layout.zone[0], layout.zone[1], z[2])

    def _apply_fingers(self, grip_cmd: float) -> None:
        self.data.ctrl[:2] = FINGER_MAX * (np.clip(grip_cmd, -1.0, 1.0) + 1.0) / 2.0

    def _physics(self, n: int) -> None:
        mujoco.mj_step(self.model, self.data, nstep=n)
        mujoco.mj_forward(self.model, self.data)  # positions current for metrics and rendering

    def grip_pos(self) -> np.ndarray:
        return self.data.site_xpos[self.ids.grip_site].copy()

    def finger_opening(self) -> float:
        return float(self.data.qpos[self.ids.finger_qpos].sum())

    def object_positions(self) -> np.ndarray:
        return self.data.xpos[self.ids.object_bodies].copy()

    def object_half_sizes(self) -> np.ndarray:
        return self.model.geom_size[self.ids.object_geoms, 0].copy()

    def grasped(self) -> np.ndarray:
        """(n,) whether both fingers touch each block."""
        touch = np.zeros((len(self.ids.object_geoms), 2), dtype=bool)
        g1, g2 = self.data.contact.geom1, self.data.contact.geom2  # the ncon active contacts
        for a, b in ((g1, g2), (g2, g1)):
            block, finger = self._block_index[a], self._finger_index[b]
            hit = (block >= 0) & (finger >= 0)
            touch[block[hit], finger[hit]] = True
        return touch.all(axis=1)

    def _agent_pos(self) -> np.ndarray:
        return np.array([*self.grip_pos(), self.finger_opening()], dtype=np.float32)

    # ------------------------------------------------------------------ rendering
    @property
    def renderer(self) -> SharedContextRenderer:
        if self._renderer is None:
            try:
                self._renderer = SharedContextRenderer(self.model, self._layout, self.image_size)
            except mujoco.FatalError as err:  # MuJoCo's own message does not say which setting fixes it
                raise RuntimeError(
                    f"tag_clutter could not open an OpenGL context for rendering (MUJOCO_GL="
                    f"{os.environ.get('MUJOCO_GL', '<unset>')}): {err}. On a machine without a display, "
                    "set MUJOCO_GL=egl (or MUJOCO_GL=osmesa with libosmesa6 installed) before starting Python."
                ) from err
        return self._renderer

    def _render(self, camera: str, hidden: np.ndarray | None = None, segmentation: bool = False) -> np.ndarray:
        """Render ``camera`` with the geoms in ``hidden`` made invisible (alpha 0)."""
        r = self.renderer
        saved = None
        if hidden is not None and len(hidden):
            saved = self.model.geom_rgba[hidden, 3].copy()
            self.model.geom_rgba[hidden, 3] = 0.0
        try:
            return r.render(self.data, camera, segmentation)
        finally:
            if saved is not None:
                self.model.geom_rgba[hidden, 3] = saved

    def segmentation(self, camera: str, hidden: np.ndarray | None = None) -> np.ndarray:
        """(H, W) geom id per pixel (-1 where no geom), with ``hidden`` geoms invisible."""
        seg = self._render(camera, hidden, segmentation=True)
        return np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)

    def target_geom(self) -> int:
        return int(self.ids.object_geoms[0])

    def movable_geoms(self) -> np.ndarray:
        """Every block and every robot geom: what the background stream removes."""
        return np.concatenate([self.ids.object_geoms, self.ids.robot_geoms])

    def _render_background(self) -> None:
        self._background = {}
        exact = self.background_source == "render"
        for cam in self.stream_cameras:
            img = self._render(cam, self.movable_geoms() if exact else None)
            if "noise" in self.suites:
                img = add_noise(img, sensor_noise(self._noise_rng, img.shape, self.perturbation_strength))
            if not exact:
                img = inpaint_background(
                    img, np.isin(self.segmentation(cam), self.movable_geoms()), self.background_source
                )
            self._background[cam] = img

    def _pixels(self) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        target = np.array([self.target_geom()])
        for cam in CAMERAS:
            img = self._render(cam)
            cf = cam in self.stream_cameras
            erased = self._render(cam, target) if cf and self.streams[naming.Stream.ERASED] else None
            if "noise" in self.suites:
                noise = sensor_noise(self._noise_rng, img.shape, self.perturbation_strength)
                img = add_noise(img, noise)
                erased = None if erased is None else add_noise(erased, noise)
            out[cam] = img
            if cam == "front":
                self._last_front = img  # what render() returns: lerobot-eval's videos cost no extra frame
            if erased is not None:
                out[naming.erased_key(cam)] = erased
            if cf and self.streams[naming.Stream.BACKGROUND]:
                out[naming.background_key(cam)] = self._background[cam]
            if cf and self.streams[naming.Stream.TARGET_MASK]:
                mask = (self.segmentation(cam) == self.target_geom()).astype(np.uint8) * 255
                out[naming.target_mask_key(cam)] = np.repeat(mask[..., None], 3, axis=2)
        return out

    def render(self) -> np.ndarray:
        """The front camera as the policy last saw it (rendered anew before the first reset)."""
        if self._last_front is None:
            return self._render("front")
        return self._last_front.copy()

    def _obs(self) -> dict:
        return {"pixels": self._pixels(), "agent_pos": self._agent_pos()}

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        # lerobot-eval marks the reset that starts a rollout; vector autoresets carry no options.
        self._rollout_start = bool((options or {}).get(NEW_ROLLOUT_OPTION))
        self._episode_seed = int(self.np_random.integers(2**31 - 1))
        # One generator per concern, so that turning a perturbation on changes nothing else.
        layout_rng, perturb_rng, noise_rng, start_rng, shift_rng = (
            np.random.default_rng([self._episode_seed, k]) for k in range(5)
        )
        self._noise_rng = noise_rng
        spread, offset = 1.0, (0.0, 0.0)
        if "layout" in self.suites:
            s = min(self.perturbation_strength, 1.0)
            spread = 1.0 - (1.0 - LAYOUT_SPREAD) * s
            offset = tuple(shift_rng.uniform(-1, 1, size=2) * np.array(LAYOUT_SHIFT) * s)
        self.layout = sample_layout(layout_rng, self.family, self.num_distractors, self.palette, spread, offset)
        self.task_description = instruction(self.family, self.layout.target)
        drawn = apply_model_perturbations(
            self.model, self.targets, self.defaults, self.suites, self.perturbation_strength, perturb_rng
        )
        self._perturbation = self._drawn(drawn, spread, offset)

        mujoco.mj_resetData(self.model, self.data)
        for joint, value in BASE_SLIDES.items():
            self._set_qpos(joint, value)
        self._place_objects(self.layout)
        start = START_POS + start_rng.uniform(-1, 1, size=3) * START_JITTER
        self._mocap_target = start + [0.0, 0.0, GRIP_OFFSET_Z]
        self.data.mocap_pos[self.ids.mocap_id] = self._mocap_target
        self.data.mocap_quat[self.ids.mocap_id] = GRIPPER_QUAT
        self._apply_fingers(1.0)
        mujoco.mj_forward(self.model, self.data)
        self._physics(10 * N_SUBSTEPS)  # let the arm settle under the weld before the episode starts
        self._start_pos = self.object_positions()
        self._metrics = EpisodeMetrics(self.family)
        self._steps = 0
        if self.streams[naming.Stream.BACKGROUND]:
            self._render_background()
        return self._obs(), self._info()

    def step(self, action):
        action = np.asarray(action, dtype=np.float64).reshape(-1)
        if action.shape != (ACTION_DIM,):
            raise ValueError(f"action must have 4 values [dx, dy, dz, grip], got shape {action.shape}")
        action = np.clip(action, -1.0, 1.0)
        body = self.grip_pos() + [0.0, 0.0, GRIP_OFFSET_Z]
        target = self._mocap_target + action[:3] * ACTION_SCALE
        # Keep the mocap target on a short leash so a blocked gripper does not wind it up.
        target = body + np.clip(target - body, -MOCAP_LEASH, MOCAP_LEASH)
        target = np.clip(target, WORKSPACE_LOW + [0, 0, GRIP_OFFSET_Z], WORKSPACE_HIGH)
        self._mocap_target = target
        self.data.mocap_pos[self.ids.mocap_id] = target
        self._apply_fingers(action[3])
        self._physics(N_SUBSTEPS)
        self._steps += 1

        before = self._metrics.score
        terminated = self._metrics.update(self._state())
        reward = self._metrics.score - before
        obs = self._obs()
        info = self._info()
        # The env truncates itself too, so gym.make without max_episode_steps still ends episodes.
        truncated = not terminated and self._steps >= self.episode_length
        if terminated or truncated:
            self._log_episode(info)
        return obs, float(reward), bool(terminated), truncated, info

    def _state(self) -> StepState:
        return StepState(
            grip=self.grip_pos(),
            opening=self.finger_opening(),
            obj_pos=self.object_positions(),
            half=self.object_half_sizes(),
            grasped=self.grasped(),
            start_pos=self._start_pos,
            zone=None if self.layout is None else self.layout.zone,
        )

    def _drawn(self, model_draws: dict[str, float], spread: float, offset: tuple[float, float]) -> dict[str, float]:
        """What this episode's perturbation drew, for ``info`` and the metrics rows (as tag_libero
        gives it), so that a failure can be traced to the camera shift or light gain that caused it."""
        if not self.suites:
            return {}
        drawn = {"episode_seed": float(self._episode_seed), **{k: float(v) for k, v in model_draws.items()}}
        if "layout" in self.suites:
            drawn.update(layout_spread=float(spread), layout_dx=float(offset[0]), layout_dy=float(offset[1]))
        if "noise" in self.suites:
            drawn["noise_sigma"] = NOISE_SIGMA * self.perturbation_strength
        return drawn

    def _info(self) -> dict:
        info = self._metrics.info()
        if self._perturbation and self._steps == 0:
            info["perturbation"] = dict(self._perturbation)
        return info

    def _log_episode(self, info: dict) -> None:
        """Append the episode's metrics to ``metrics_path`` (lerobot-eval only aggregates success
        and reward, so this is where wrong_object and near_miss are summed from)."""
        if not self.metrics_path:
            return
        row = {
            "task": self.task,
            "episode_seed": self._episode_seed,
            "instruction": self.task_description,
            "steps": self._steps,
            "rollout_start": self._rollout_start,
            **{k: (bool(v) if isinstance(v, bool) else float(v)) for k, v in info.items() if k != "perturbation"},
        }
        if self._perturbation:
            row["perturbation"] = self._perturbation
        path = Path(self.metrics_path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "a") as f:  # one short line per write: safe across async workers
            f.write(json.dumps(row) + os.linesep)

    def close(self):
        self._renderer = None  # its render context is shared with the process's other scenes of this layout
