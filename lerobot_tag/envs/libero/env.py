"""``TagLiberoEnv``: LeRobot's ``LiberoEnv`` plus exact ``_background``, ``_erased`` and ``_target_mask``.

Everything LeRobot's env does (task, init states, settle steps, control mode, success, the observation
layout) is inherited; the streams are added to ``obs['pixels']`` beside their camera, in the camera's raw
orientation, so LeRobot's ``LiberoProcessorStep`` turns them exactly like the camera.

Same physics state: robosuite's camera sensor samples on a timer inside the control step's substeps
(which substep drifts with floating-point time), so its image is not always the state at the end of the
step. For a camera with streams, this env switches that sensor off and renders the camera itself at
the end of the step, from the same ``MjData`` as its streams; the render count stays one per camera
plus one per stream (the background of a fixed camera once per episode).

Perturbations (``perturbation``, docs/libero.md): the model suites and the layout jitter act through
``perturb.HookedEnv`` inside LeRobot's reset, so the first observation and every stream are rendered
under them; sensor noise is added here to each camera frame and, identically, to its background and
erased streams.

Which episode: LeRobot's env sets init state ``init_state_id`` at a reset and then advances it (by the
number of sub-envs), so a reset seed alone does not name an episode. ``info["init_state_id"]`` (at the reset
and every step) is the init state this episode started from (-1 with ``init_states=False``), and with
``metrics_path`` every finished episode appends a JSON line with it, its seed and its success.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

from lerobot.envs.libero import LiberoEnv
from lerobot.envs.utils import NEW_ROLLOUT_OPTION

from ... import naming
from .configs import DEFAULT_CAMERA_NAME_MAPPING, check_perturbation
from .init_states import load_init_states
from .perturb import MODEL_SUITES, HookedEnv, LiberoPerturbation
from .scene import SceneRenderer, goal_targets, object_geoms, robot_geoms

IMAGE_SUFFIX = "_image"  # robosuite names a camera's observation <camera>_image


class TagLiberoEnv(LiberoEnv):
    def __init__(
        self,
        task_suite: Any,
        task_id: int,
        task_suite_name: str,
        *,
        erased: bool = False,
        background: bool = False,
        target_mask: bool = False,
        stream_cameras: tuple[str, ...] | list[str] = ("image",),
        init_states: bool = True,
        hard_reset: bool = True,
        perturbation: str = "none",
        perturbation_strength: float = 1.0,
        metrics_path: str | None = None,
        **kwargs: Any,
    ):
        if not hard_reset and not init_states:
            raise ValueError("hard_reset=False requires init_states=True")
        cameras = kwargs.get("camera_name", "agentview_image,robot0_eye_in_hand_image")
        cameras = [c.strip() for c in cameras.split(",")] if isinstance(cameras, str) else list(cameras)
        suites = check_perturbation(perturbation, perturbation_strength, init_states, cameras)
        # LeRobot's loader expects torch-pickled ``.pruned_init`` files; load ours after (either format).
        super().__init__(task_suite, task_id, task_suite_name, init_states=False, hard_reset=True, **kwargs)
        self.init_states, self.hard_reset = init_states, hard_reset
        if init_states:
            self._init_states = load_init_states(task_suite, task_id, self.is_libero_plus)

        self.streams = {
            naming.Stream.BACKGROUND: background,
            naming.Stream.ERASED: erased,
            naming.Stream.TARGET_MASK: target_mask,
        }
        mapping = self.camera_name_mapping or DEFAULT_CAMERA_NAME_MAPPING
        named = {mapping.get(raw, raw): raw for raw in self.camera_name}
        missing = sorted(set(stream_cameras) - set(named))
        if missing:
            raise ValueError(f"stream_cameras {missing} are not cameras of this env; choose among {list(named)}.")
        enabled = [s for s in naming.Stream if self.streams[s]]
        self.stream_keys = [naming.stream_key(cam, s) for cam in named if cam in stream_cameras for s in enabled]
        # LeRobot camera name -> robosuite observation name, for the cameras this env renders itself
        self.stream_cameras = {cam: raw for cam, raw in named.items() if cam in stream_cameras and self.stream_keys}
        box = spaces.Box(0, 255, shape=(self.observation_height, self.observation_width, 3), dtype=np.uint8)
        pixels = dict(self.observation_space["pixels"].spaces) | {k: box for k in self.stream_keys}
        self.observation_space = spaces.Dict({**self.observation_space.spaces, "pixels": spaces.Dict(pixels)})

        self._scene: SceneRenderer | None = None
        self._background: dict[str, np.ndarray] = {}
        self._hidden: dict[naming.Stream, np.ndarray] = {}
        self.target_names: list[str] = []
        self._last_frame: np.ndarray | None = None
        self.camera_keys = list(named)  # the LeRobot names of every camera, in observation order
        self.perturbation = LiberoPerturbation(suites, float(perturbation_strength))
        self.task_suite_name = task_suite_name
        self.metrics_path = metrics_path
        self.episode_init_state_id = -1  # the init state the current episode started from (-1: none set)
        self._episode = {"seed": None, "steps": 0, "rollout_start": False, "logged": True}

    # ------------------------------------------------------------------ scene
    def _ensure_env(self) -> None:
        if self._env is not None:
            return
        super()._ensure_env()
        from robosuite import macros
        from robosuite.utils.mjcf_utils import IMAGE_CONVENTION_MAPPING

        inner = self._env.env
        flip = IMAGE_CONVENTION_MAPPING[macros.IMAGE_CONVENTION] == -1
        self._scene = SceneRenderer(inner, self.observation_width, self.observation_height, flip_rows=flip)
        for raw in self.stream_cameras.values():  # rendered by _format_raw_obs instead (observables survive resets)
            inner.modify_observable(observable_name=raw, attribute="enabled", modifier=False)
        self._env = HookedEnv(self._env, self._perturb_model, self._perturb_init_state)

    def set_perturbation(self, perturbation: str, perturbation_strength: float = 1.0) -> None:
        """Perturb the episodes from the next reset on (one built env for several suites: the pictures, tests)."""
        cameras = list(self.camera_name)
        suites = check_perturbation(perturbation, perturbation_strength, self.init_states, cameras)
        self.perturbation.suites, self.perturbation.strength = suites, float(perturbation_strength)

    @property
    def _keeps_frame(self) -> bool:
        return bool(self.stream_keys) or "noise" in self.perturbation.suites

    def _perturb_model(self, raw_obs):
        """Right after LIBERO's own reset: this episode's draws and model edits (gym's generator is seeded)."""
        self.perturbation.begin_episode(self.np_random)
        inner = self._env.env
        self.perturbation.edit_model(inner, self.task)
        if self.perturbation.suites & MODEL_SUITES and not self.init_states:
            inner.sim.forward()  # no init state follows: observe again, under the edits
            raw_obs = inner._get_observations(force_update=True)
        return raw_obs

    def _perturb_init_state(self, state: np.ndarray) -> np.ndarray:
        return self.perturbation.jitter(self._env.env, state)

    def _find_geoms(self) -> None:
        """Geom sets of the current model (a hard reset rebuilds it, so this runs at every reset)."""
        inner = self._env.env
        model = self._scene.model

        def geoms(names) -> list[np.ndarray]:
            return [object_geoms(model, inner.obj_body_id[name]) for name in names]

        robot_root = model.body(inner.robots[0].robot_model.root_body).id
        self.target_names = goal_targets(inner.parsed_problem["goal_state"], inner.objects_dict, inner.fixtures_dict)
        target = np.concatenate([np.zeros(0, dtype=int), *geoms(self.target_names)])
        self._hidden = {
            naming.Stream.BACKGROUND: np.concatenate([*geoms(inner.objects_dict), robot_geoms(model, robot_root)]),
            naming.Stream.ERASED: target,
            naming.Stream.TARGET_MASK: target,
        }

    def camera(self, cam: str) -> str:
        """robosuite's camera name for a LeRobot camera name (``image`` -> ``agentview``)."""
        return self.stream_cameras[cam].removesuffix(IMAGE_SUFFIX)

    def hidden_geoms(self, stream: naming.Stream) -> np.ndarray:
        """The geoms ``stream`` hides (background: the bddl objects and the robot; erased: the targets) or,
        for the mask, shows."""
        return self._hidden[stream]

    def _format_raw_obs(self, raw_obs):
        if self.stream_cameras:
            rendered = {raw: self._scene.rgb(self.camera(cam)) for cam, raw in self.stream_cameras.items()}
            raw_obs = dict(raw_obs) | rendered
        return super()._format_raw_obs(raw_obs)

    def _add_streams(self, pixels: dict[str, np.ndarray], new_episode: bool) -> None:
        enabled = [s for s in naming.Stream if self.streams[s]]
        for cam in self.stream_cameras:
            pixels.update(
                self._scene.streams(self.camera(cam), cam, enabled, self._hidden, self._background, new_episode)
            )

    def _keep_frame(self, pixels: dict[str, np.ndarray]) -> None:
        """The first camera as LeRobot's ``render`` shows it: lerobot-eval's videos then cost no extra render
        (LeRobot's ``render`` reads robosuite's cached sensor images, which are off for stream cameras)."""
        self._last_frame = next(iter(pixels.values()))[::-1, ::-1].copy()

    def render(self):
        if self._keeps_frame and self._last_frame is not None:
            return self._last_frame.copy()
        return super().render()

    def _observe(self, pixels: dict[str, np.ndarray], new_episode: bool) -> None:
        if self.stream_keys:
            self._add_streams(pixels, new_episode)
        self.perturbation.add_noise(pixels, self.camera_keys)
        if self._keeps_frame:
            self._keep_frame(pixels)

    # ------------------------------------------------------------------ episodes
    def _next_init_state_id(self) -> int:
        """The init state LeRobot's reset is about to set (it advances ``init_state_id`` after setting it)."""
        if not self.init_states or self._init_states is None or not len(self._init_states):
            return -1
        return int(self.init_state_id % len(self._init_states))

    def _log_episode(self, info: dict) -> None:
        """Append the finished episode to ``metrics_path``: one JSON line, written once (safe across async
        workers), so that a failure can be replayed from its init state."""
        episode = self._episode
        if not self.metrics_path or episode["logged"]:
            return
        episode["logged"] = True
        row = {
            "suite": self.task_suite_name,
            "task_id": int(self.task_id),
            "task": self.task,
            "init_state_id": self.episode_init_state_id,
            "seed": episode["seed"],
            "episode_index": int(self.episode_index),
            "steps": episode["steps"],
            "is_success": bool(info.get("is_success", False)),
            "rollout_start": episode["rollout_start"],
        }
        if self.perturbation.suites:
            row["perturbation"] = self.perturbation.info()
        path = Path(self.metrics_path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "a") as f:  # one short line per write
            f.write(json.dumps(row) + os.linesep)

    # ------------------------------------------------------------------ gym API
    def reset(self, seed=None, **kwargs):
        self.episode_init_state_id = self._next_init_state_id()
        observation, info = super().reset(seed=seed, **kwargs)
        self._find_geoms()
        self._observe(observation["pixels"], new_episode=True)
        # lerobot-eval marks the reset that starts a rollout; a vector env's autoreset passes no options
        rollout_start = bool((kwargs.get("options") or {}).get(NEW_ROLLOUT_OPTION))
        seed = None if seed is None else int(seed)
        self._episode = {"seed": seed, "steps": 0, "rollout_start": rollout_start, "logged": False}
        info["init_state_id"] = self.episode_init_state_id
        if self.perturbation.suites:
            info["perturbation"] = self.perturbation.info()
        return observation, info

    def step(self, action: np.ndarray):
        observation, reward, terminated, truncated, info = super().step(action)
        self._observe(observation["pixels"], new_episode=False)
        info["init_state_id"] = self.episode_init_state_id
        self._episode["steps"] += 1
        # LeRobot's env never truncates: lerobot-eval stops a rollout at _max_episode_steps itself
        if terminated or truncated or self._episode["steps"] >= self._max_episode_steps:
            self._log_episode(info)
        return observation, reward, terminated, truncated, info
