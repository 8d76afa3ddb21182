"""A scripted expert that reads the simulator state (never pixels), with DART-style noise.

``ScriptedExpert.act`` returns ``(clean, executed)``: the expert's action for the current state,
and that action plus seeded Gaussian noise on the xyz part. Recording the clean action while
executing the noisy one puts recoveries from small errors into the data (Laskey et al., DART).
The expert is closed-loop, so it corrects the noise on the next step.
"""

from __future__ import annotations

import numpy as np

from .env import ACTION_SCALE, TagClutterEnv
from .metrics import REACH_Z
from .tasks import TABLE_TOP_Z

TRAVEL_Z = TABLE_TOP_Z + 0.12  # grip height for moving over the other blocks
GRASP_MIN_Z = TABLE_TOP_Z + 0.021  # keeps the fingertips off the table
OPEN, CLOSE = 1.0, -1.0


def _toward(goal: np.ndarray, pos: np.ndarray, gain: float = 1.0) -> np.ndarray:
    return np.clip(gain * (goal - pos) / ACTION_SCALE, -1.0, 1.0)


class ScriptedExpert:
    def __init__(self, env: TagClutterEnv, noise_std: float = 0.3, seed: int = 0):
        self.env = env
        self.noise_std = noise_std
        self.rng = np.random.default_rng(seed)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.phase = "approach"
        self.wait = 0

    def act(self) -> tuple[np.ndarray, np.ndarray]:
        env = self.env
        grip = env.grip_pos()
        obj = env.object_positions()[0]
        half = float(env.object_half_sizes()[0])
        if env.family == "reach":
            clean = self._reach(grip, obj, half)
        else:
            clean = self._pick_place(grip, obj, half)
        noisy = clean.copy()
        if self.noise_std > 0:
            noisy[:3] += self.rng.normal(0.0, self.noise_std, size=3)
        return clean.astype(np.float32), np.clip(noisy, -1, 1).astype(np.float32)

    # ------------------------------------------------------------------ reach
    def _reach(self, grip: np.ndarray, obj: np.ndarray, half: float) -> np.ndarray:
        xy = np.linalg.norm(grip[:2] - obj[:2])
        hover = obj[2] + half + 0.5 * REACH_Z
        goal_z = hover if xy < 0.03 else max(TRAVEL_Z, hover)
        # Descend as soon as the xy error is small; the grip point stays above the block.
        goal = np.array([obj[0], obj[1], goal_z])
        return np.array([*_toward(goal, grip, gain=1.2), OPEN])

    # ------------------------------------------------------------------ pick and place
    def _pick_place(self, grip: np.ndarray, obj: np.ndarray, half: float) -> np.ndarray:
        env = self.env
        zone = env.layout.zone
        grasp_z = max(obj[2], GRASP_MIN_Z)
        rest_z = TABLE_TOP_Z + half
        held = bool(env.grasped()[0]) and obj[2] > rest_z + 0.005
        xy = np.linalg.norm(grip[:2] - obj[:2])
        p = self.phase

        if p in ("lift", "carry", "lower") and not env.grasped()[0]:
            p = "approach"  # dropped it: start over
        if p == "approach":
            goal = np.array([obj[0], obj[1], TRAVEL_Z])
            if grip[2] < TRAVEL_Z - 0.03 and xy > 0.02:
                goal = np.array([grip[0], grip[1], TRAVEL_Z])  # rise first, then travel
            if xy < 0.012:
                p = "descend"
            action = np.array([*_toward(goal, grip), OPEN])
        if p == "descend":
            goal = np.array([obj[0], obj[1], grasp_z])
            if xy > 0.025:
                p = "approach"
            elif abs(grip[2] - grasp_z) < 0.008 and xy < 0.01:
                p, self.wait = "close", 0
            action = np.array([*_toward(goal, grip), OPEN])
        if p == "close":
            goal = np.array([obj[0], obj[1], grasp_z])
            self.wait += 1
            if self.wait >= 6:
                p = "lift"
            action = np.array([*_toward(goal, grip, gain=0.5), CLOSE])
        if p == "lift":
            goal = np.array([grip[0], grip[1], TRAVEL_Z + 0.02])
            if grip[2] > TRAVEL_Z - 0.01 and held:
                p = "carry"
            action = np.array([*_toward(goal, grip), CLOSE])
        if p == "carry":
            # Steer the block (it may sit off-centre between the fingers), not the grip point.
            goal = np.array([*(grip[:2] + zone - obj[:2]), TRAVEL_Z + 0.02])
            if np.linalg.norm(obj[:2] - zone) < 0.01:
                p = "lower"
            action = np.array([*_toward(goal, grip), CLOSE])
        if p == "lower":
            # Bring the block's centre (not the grip point) to its resting height.
            goal = np.array([grip[0], grip[1], grip[2] + (rest_z + 0.004 - obj[2])])
            goal[:2] += zone - obj[:2]
            if obj[2] < rest_z + 0.006:
                p, self.wait = "release", 0
            action = np.array([*_toward(goal, grip), CLOSE])
        if p == "release":
            self.wait += 1
            if self.wait >= 5:
                p = "retreat"
            action = np.array([0.0, 0.0, 0.0, OPEN])
        if p == "retreat":
            goal = np.array([grip[0], grip[1], TRAVEL_Z])
            action = np.array([*_toward(goal, grip), OPEN])
        self.phase = p
        return action


def run_expert_episode(
    env: TagClutterEnv, seed: int, noise_std: float = 0.3, on_step=None
) -> dict[str, float | bool | int]:
    """Roll out the expert once; ``on_step(obs, clean_action, info)`` sees each recorded step.
    Returns the final info plus the episode length."""
    obs, info = env.reset(seed=seed)
    expert = ScriptedExpert(env, noise_std=noise_std, seed=seed + 1_000_003)
    steps = 0
    for steps in range(1, env.episode_length + 1):
        clean, executed = expert.act()
        next_obs, _, terminated, _, next_info = env.step(executed)
        if on_step is not None:
            on_step(obs, clean, next_info, terminated or steps == env.episode_length)
        obs, info = next_obs, next_info
        if terminated:
            break
    return {**info, "steps": steps}
