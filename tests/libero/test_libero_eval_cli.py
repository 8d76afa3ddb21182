"""lerobot-eval on a real LIBERO task with a tiny random-weight tag_pi0 and guidance on, offline.

``uncond_mode=background`` with no background file succeeds only if the env's
``observation.images.image_background`` reaches the policy at every step. The env's ``metrics_path`` rows
name the init state each of the two episodes started from (LeRobot's env moves to the next one at each reset).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("libero.libero")

from libero_helpers import write_tiny_checkpoint  # noqa: E402

LEROBOT_EVAL = str(Path(sys.executable).with_name("lerobot-eval"))
SIZE, STEPS = 96, 3


@pytest.mark.slow
def test_guided_lerobot_eval_on_tag_libero(tmp_path):
    ckpt = write_tiny_checkpoint(tmp_path / "tiny_tag_pi0", SIZE)
    out = tmp_path / "eval"
    metrics = tmp_path / "metrics.jsonl"
    args = [
        LEROBOT_EVAL,
        f"--policy.path={ckpt}",
        "--policy.device=cpu",
        "--policy.guidance_scale=1.25",
        # no --policy.guided_cameras: by default TAG guides "image" and never the wrist camera "image2"
        "--policy.uncond_mode=background",
        "--env.type=tag_libero",
        "--env.task=libero_object",
        "--env.task_ids=[0]",
        "--env.background=true",
        f"--env.observation_height={SIZE}",
        f"--env.observation_width={SIZE}",
        f"--env.episode_length={STEPS}",
        f"--env.metrics_path={metrics}",
        "--eval.n_episodes=2",
        "--eval.batch_size=1",
        "--eval.use_async_envs=false",
        f"--output_dir={out}",
    ]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.run(args, capture_output=True, text=True, env=env, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    info = json.loads((out / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 2
    assert info["per_task"][0]["task_group"] == "libero_object" and info["per_task"][0]["task_id"] == 0
    assert Path(info["overall"]["video_paths"][0]).is_file()
    # one row per episode: LeRobot's env set init state 0, then 1; each rollout's reset seed is lerobot-eval's
    rows = [json.loads(line) for line in metrics.read_text().splitlines()]
    assert [(r["init_state_id"], r["rollout_start"], r["steps"]) for r in rows] == [(0, True, STEPS), (1, True, STEPS)]
    assert all(r["suite"] == "libero_object" and r["task_id"] == 0 and r["is_success"] is False for r in rows)
    assert len({r["seed"] for r in rows}) == 2 and all(isinstance(r["seed"], int) for r in rows)
