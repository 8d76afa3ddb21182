"""Grounding metrics computed from simulator state every step.

- ``is_success``: reach: the gripper hovers over the target; pick_place: the target rests in the
  white area, released.
- ``wrong_object`` (latched): reach: the gripper reached a distractor (the episode ends);
  pick_place: a distractor was grasped, lifted or pushed more than ``MOVED`` (lifting one ends it).
- ``near_miss`` (latched, false once the episode succeeds): reach: the gripper came within
  ``NEAR`` of the target without reaching it; pick_place: the gripper closed on nothing within
  ``NEAR`` of the target.
- ``process_score`` in [0, 1], the highest stage reached (VLABench-style): reach: approached 0.5,
  reached 1; pick_place: reached 0.25, grasped 0.5, lifted 0.75, placed 1.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .tasks import TABLE_TOP_Z, ZONE_HALF

REACH_XY = 0.025  # reach success: grip point within this xy distance of the block centre ...
REACH_Z = 0.05  # ... and at most this high above its top face
NEAR = 0.06
MOVED = 0.03
LIFTED = 0.03
CLOSED_ON_NOTHING = 0.008  # finger opening (m) below which the gripper holds nothing
REACH_STAGES = {"approached": 0.5, "reached": 1.0}
PICK_STAGES = {"reached": 0.25, "grasped": 0.5, "lifted": 0.75, "placed": 1.0}


@dataclass
class StepState:
    """What the metrics need from the simulator at one step."""

    grip: np.ndarray  # (3,) grip point between the fingers
    opening: float  # finger opening (m)
    obj_pos: np.ndarray  # (n, 3) block centres, target first
    half: np.ndarray  # (n,) block half sizes
    grasped: np.ndarray  # (n,) bool, both fingers touch the block
    start_pos: np.ndarray  # (n, 3) block centres at reset
    zone: np.ndarray | None


def hovering(grip: np.ndarray, pos: np.ndarray, half: float) -> bool:
    return bool(np.linalg.norm(grip[:2] - pos[:2]) < REACH_XY and grip[2] - (pos[2] + half) < REACH_Z)


@dataclass
class EpisodeMetrics:
    family: str
    success: bool = False
    wrong_object: bool = False
    near_event: bool = False
    score: float = 0.0
    stages: dict[str, float] = field(init=False)

    def __post_init__(self):
        self.stages = REACH_STAGES if self.family == "reach" else PICK_STAGES

    def _stage(self, name: str) -> None:
        self.score = max(self.score, self.stages[name])

    def update(self, s: StepState) -> bool:
        """Update from one step; returns whether the episode terminates."""
        tgt, half = s.obj_pos[0], s.half[0]
        xy = float(np.linalg.norm(s.grip[:2] - tgt[:2]))
        if self.family == "reach":
            return self._update_reach(s, tgt, half, xy)
        return self._update_pick(s, tgt, half, xy)

    def _update_reach(self, s: StepState, tgt: np.ndarray, half: float, xy: float) -> bool:
        if xy < NEAR and s.grip[2] - (tgt[2] + half) < REACH_Z + NEAR:
            self.near_event = True
            self._stage("approached")
        if hovering(s.grip, tgt, half):
            self.success = True
            self._stage("reached")
            return True
        if any(hovering(s.grip, p, h) for p, h in zip(s.obj_pos[1:], s.half[1:], strict=True)):
            self.wrong_object = True
            return True
        return False

    def _update_pick(self, s: StepState, tgt: np.ndarray, half: float, xy: float) -> bool:
        rest_z = TABLE_TOP_Z + half
        if xy < 0.02 and abs(s.grip[2] - tgt[2]) < half + 0.01:
            self._stage("reached")
        if s.grasped[0]:
            self._stage("grasped")
            if tgt[2] > rest_z + LIFTED:
                self._stage("lifted")
        elif s.opening < CLOSED_ON_NOTHING and np.linalg.norm(s.grip - tgt) < NEAR:
            self.near_event = True
        terminate = False
        for i in range(1, len(s.half)):
            moved = np.linalg.norm(s.obj_pos[i, :2] - s.start_pos[i, :2]) > MOVED
            lifted = s.obj_pos[i, 2] > TABLE_TOP_Z + s.half[i] + LIFTED
            if s.grasped[i] or moved or lifted:
                self.wrong_object = True
            terminate |= bool(lifted)
        if s.zone is not None and not s.grasped[0]:
            inside = bool(np.all(np.abs(tgt[:2] - s.zone) < ZONE_HALF))
            resting = tgt[2] < rest_z + 0.005
            released = s.opening > 2 * half + 0.004
            if inside and resting and released:
                self.success = True
                self._stage("placed")
                terminate = True
        return terminate

    def info(self) -> dict[str, float | bool]:
        return {
            "is_success": self.success,
            "wrong_object": self.wrong_object,
            "near_miss": self.near_event and not self.success,
            "process_score": float(self.score),
        }


METRIC_KEYS = ("is_success", "wrong_object", "near_miss", "process_score")


def summarize(path: str) -> dict[str, float]:
    """Mean of each metric over the episodes a ``metrics_path`` JSONL file holds (one row each).

    lerobot-eval keeps stepping a finished sub-env of a batch (gymnasium autoresets it) until the
    whole batch is done; the episodes it then finishes would bias the means towards short ones.
    When the file holds rows of episodes that lerobot-eval started (``rollout_start``), only
    those count.
    """
    import json

    with open(path) as f:
        rows = [json.loads(line) for line in f if line.strip()]
    if any(r.get("rollout_start") for r in rows):
        rows = [r for r in rows if r.get("rollout_start")]
    if not rows:
        raise ValueError(f"{path} holds no episodes; was the env run with --env.metrics_path={path}?")
    mean = {k: float(np.mean([float(r[k]) for r in rows])) for k in METRIC_KEYS}
    out = {f"pc_{k}": 100.0 * mean[k] for k in ("is_success", "wrong_object", "near_miss")}
    out["avg_process_score"] = mean["process_score"]
    out["n_episodes"] = len(rows)
    return out


if __name__ == "__main__":
    import json
    import sys

    if len(sys.argv) != 2:
        raise SystemExit("usage: python -m lerobot_tag.envs.metrics <metrics.jsonl>")
    print(json.dumps(summarize(sys.argv[1]), indent=2))
