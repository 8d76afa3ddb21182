"""Replaying a LIBERO demonstration in ``TagLiberoEnv`` from its first recorded state, with exact streams.

**The demo's scene.** LIBERO draws the fixtures' poses (cabinet, stove) at every reset into the model
(``body_pos``), not into the MuJoCo state, and stores each demo's model as its ``model_file`` attribute. As
LIBERO's own ``scripts/create_dataset.py`` does, the replay rebuilds the sim from that XML
(``reset_from_xml_string``, its asset paths mapped to this installation) before setting ``states[0]``; a
demo recorded after another reset than the replay's would otherwise diverge at its first step. A file
without the attribute is replayed in the scene of the env's own reset.

**Reset to ``states[0]``, nothing else.** A hard reset (a fresh ``MjData``), no settle steps, then LIBERO's
``set_init_state`` (``set_state_from_flattened`` + ``mj_forward``). Two pieces of controller state are not in
MuJoCo's state: the arm controller caches the end-effector pose of the state it last read (the reset pose,
not ``states[0]``), and robosuite's Panda gripper moves its command by 0.01 per substep towards the
commanded sign. The replay makes the arm controller read ``states[0]`` and brings the gripper command to
where holding the first action's gripper sign leads (LIBERO's ``states[0]`` follows several steps of it).
Without the two, the first steps diverge (gripper velocity off by 0.1 rad/s after one step, measured);
with them, replaying a demonstration recorded in this venv reproduces its states to 1e-11.

**Checks.** After every action, each camera image must reach ``min_psnr`` against the recorded one and the
state must stay within ``max_state_error`` of the recorded one; the first failure drops the demo, with its
step and reason.

**Same physics state as the recorded frames.** LIBERO's images are robosuite's camera sensor images, which
the sensor samples on a timer inside the 25 substeps of a control step (at 0.048 of 0.05 s here), not at
the end. The replay keeps that sensor for every camera and renders the streams from inside it, at the
moment it samples, from the same ``MjData``: the camera is the image LIBERO would record, and each stream
is the render of that moment with its geoms hidden (scene.py).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ... import naming
from .configs import DEFAULT_CAMERA_NAME_MAPPING
from .demos import Demo, local_model_xml

IMAGE_SUFFIX = "_image"


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """Peak signal-to-noise ratio of two uint8 images in dB; ``inf`` when they are identical."""
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return float("inf") if mse == 0 else 10.0 * np.log10(255.0**2 / mse)


def settle_gripper_command(gripper, action: np.ndarray) -> None:
    """Bring a gripper's accumulated command to where holding ``action`` leads (a stateless gripper is left
    as it is)."""
    if not hasattr(gripper, "current_action"):
        return
    for _ in range(int(np.ceil(2.0 / getattr(gripper, "speed", 1.0))) + 1):
        gripper.format_action(np.atleast_1d(action))


class DemoReplayer:
    """One ``TagLiberoEnv`` (streams off: the streams are rendered here, at the sensor's moment) for a task."""

    def __init__(
        self,
        suite: str,
        task_id: int,
        cameras: Sequence[str],
        image_shape: tuple[int, int],
        streams: Sequence[naming.Stream],
        stream_cameras: Sequence[str],
        control_freq: int = 20,
    ):
        from lerobot.envs.libero import _get_suite

        from .env import TagLiberoEnv

        self.names = {raw: DEFAULT_CAMERA_NAME_MAPPING.get(raw, raw) for raw in cameras}
        unknown = sorted(set(stream_cameras) - set(self.names.values()))
        if unknown:
            raise ValueError(
                f"--env.stream_cameras {unknown} are not cameras of the file; choose among {list(self.names.values())}."
            )
        self.stream_cameras = {cam: raw for raw, cam in self.names.items() if cam in stream_cameras}
        self.streams = list(streams)
        self.env = TagLiberoEnv(
            _get_suite(suite),
            task_id,
            suite,
            camera_name=list(cameras),
            observation_height=image_shape[0],
            observation_width=image_shape[1],
            obs_type="pixels_agent_pos",
            num_steps_wait=0,
            init_states=False,
            control_freq=control_freq,
        )
        self._pending: dict[str, np.ndarray] = {}
        self._capturing = False
        self._background: dict[str, np.ndarray] = {}

    @property
    def task_description(self) -> str:
        return self.env.task_description

    @property
    def _inner(self):
        return self.env._env.env

    def stream_keys(self) -> list[str]:
        return [naming.stream_key(cam, s) for cam in self.stream_cameras for s in naming.Stream if s in self.streams]

    def sim_state(self) -> np.ndarray:
        return self._inner.sim.get_state().flatten()

    # ------------------------------------------------------------------ streams
    def _render_streams(self, cam: str, new_episode: bool) -> dict[str, np.ndarray]:
        hidden = {s: self.env.hidden_geoms(s) for s in self.streams}
        view = self.stream_cameras[cam].removesuffix(IMAGE_SUFFIX)
        return self.env._scene.streams(view, cam, self.streams, hidden, self._background, new_episode)

    def _hook_sensors(self) -> None:
        """Render each stream camera's streams when robosuite's sensor samples it (a hard reset re-creates the
        sensors, so this runs after every reset)."""
        inner = self._inner
        for cam, raw in self.stream_cameras.items():
            sensor = inner._observables[raw]._sensor
            sensor = getattr(sensor, "tag_original", sensor)

            def sampled(obs_cache, sensor=sensor, cam=cam):
                image = sensor(obs_cache)
                if self._capturing:  # not robosuite's validity probe of the new sensor
                    self._pending.update(self._render_streams(cam, new_episode=False))
                return image

            sampled.__modality__ = sensor.__modality__
            sampled.tag_original = sensor
            inner.modify_observable(observable_name=raw, attribute="sensor", modifier=sampled)

    # ------------------------------------------------------------------ replay
    def reset(self, state: np.ndarray, first_action: np.ndarray, model_xml: str | None = None) -> dict:
        """The env at ``state``, in the scene ``model_xml`` describes (the demo's ``model_file``: its fixture
        poses) where given, as LIBERO's own ``create_dataset.py`` restores a demo."""
        env = self.env
        if model_xml is None or env._env is None:
            env.reset(seed=0)  # hard reset; init_states=False and num_steps_wait=0: no init state, no settle step
        if model_xml is not None:
            # a new sim (a fresh MjData) from the XML, reset without sampling: the env's own hard reset would
            # build a model only to replace it, so it runs only to build the env
            env._env.reset_from_xml_string(model_xml)
            env._find_geoms()  # the geoms of the new model
            for robot in self._inner.robots:  # its controllers are new: LeRobot's control mode, as its reset sets it
                robot.controller.use_delta = env.control_mode == "relative"
        model = env._scene.model
        if len(state) != 1 + model.nq + model.nv:
            raise ValueError(
                f"the demonstration's states have {len(state)} values, this task's model takes 1 + nq + nv = "
                f"{1 + model.nq + model.nv} (time, qpos, qvel): the file was recorded on another scene; check "
                "--suite / --task_id."
            )
        raw = env._env.set_init_state(state)
        for robot in self._inner.robots:
            robot.controller.update(force=True)
            settle_gripper_command(robot.gripper, np.asarray(first_action)[-robot.gripper.dof :])
        obs = env._format_raw_obs(raw)
        self._hook_sensors()
        for cam in self.stream_cameras:  # the sensors sampled in set_init_state, at this same MjData
            obs["pixels"].update(self._render_streams(cam, new_episode=True))
        return obs

    def step(self, action: np.ndarray) -> dict:
        self._pending.clear()
        self._capturing = True
        try:
            obs, *_ = self.env.step(np.asarray(action, dtype=np.float64))
        finally:
            self._capturing = False
        want = self.stream_keys()
        if not set(want) <= set(self._pending):
            raise RuntimeError(f"robosuite's camera sensor did not sample {sorted(set(want) - set(self._pending))}.")
        obs["pixels"].update({k: self._pending[k] for k in want})
        return obs

    def close(self) -> None:
        self.env.close()


@dataclass
class ReplayResult:
    """Rows (observations before each action) of a kept demo, or where it diverged."""

    rows: list[dict] = field(default_factory=list)
    psnr: dict[str, list[float]] = field(default_factory=dict)  # LeRobot camera name -> per step
    max_state_error: float = 0.0
    # {"first_diverging_step", "check": "image" with "camera" and "psnr", or "state" with "state_error"; "reason"}
    diverged: dict | None = None


def replay_demo(
    replayer: DemoReplayer, demo: Demo, min_psnr: float, max_state_error: float = float("inf")
) -> ReplayResult:
    """Replay ``demo``; after action ``k`` each camera image must match the recorded ``obs[k]`` within ``min_psnr``,
    and the state ``states[k + 1]`` within ``max_state_error`` (largest absolute difference over time, qpos, qvel).

    The demo is restored first: its scene from ``model_file`` where the file has one (the fixture poses LIBERO drew
    at the reset it was recorded after), then ``states[0]``. Row ``k`` is the observation the robot had when it took
    action ``k``: the reset frame at ``states[0]`` for ``k = 0``, the frame after action ``k - 1`` otherwise (the frame
    LIBERO records after the last action is checked, not kept). ``first_diverging_step`` is the first action after
    which the state or an image no longer matches.
    """
    result = ReplayResult(psnr={replayer.names[c]: [] for c in demo.frames})
    model_xml = None if demo.model_file is None else local_model_xml(demo.model_file, demo.name)
    obs = replayer.reset(demo.states[0], demo.actions[0], model_xml)
    for k, action in enumerate(demo.actions):
        result.rows.append(obs)
        obs = replayer.step(action)
        for raw, frames in demo.frames.items():
            cam = replayer.names[raw]
            value = psnr(obs["pixels"][cam], frames[k])
            result.psnr[cam].append(value)
            if value < min_psnr:
                result.diverged = {
                    "first_diverging_step": k,
                    "check": "image",
                    "psnr": round(value, 2),
                    "camera": cam,
                    "reason": f"step {k}: {cam} {value:.2f} dB < --min_psnr={min_psnr:g}",
                }
                return result
        if k + 1 < len(demo.states):
            error = float(np.abs(replayer.sim_state() - demo.states[k + 1]).max())
            result.max_state_error = max(result.max_state_error, error)
            if error > max_state_error:
                result.diverged = {
                    "first_diverging_step": k,
                    "check": "state",
                    "state_error": error,
                    "reason": f"step {k}: state error {error:.3g} > --max_state_error={max_state_error:g}",
                }
                return result
    return result
