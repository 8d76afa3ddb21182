"""One short ``lerobot-eval`` run on tag_clutter with a tiny from-scratch ACT policy."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from lerobot_tag.envs.metrics import summarize


@pytest.mark.slow
def test_lerobot_eval_cli(tmp_path):
    out = tmp_path / "eval"
    metrics = tmp_path / "metrics.jsonl"
    exe = Path(sys.executable).parent / "lerobot-eval"
    cmd = [
        str(exe),
        "--env.type=tag_clutter",
        "--env.task=reach",
        "--env.image_size=48",
        "--env.episode_length=15",
        f"--env.metrics_path={metrics}",
        "--policy.type=act",
        "--policy.device=cpu",
        "--policy.pretrained_backbone_weights=null",
        "--policy.dim_model=32",
        "--policy.dim_feedforward=64",
        "--policy.n_heads=2",
        "--policy.n_encoder_layers=1",
        "--policy.n_decoder_layers=1",
        "--policy.use_vae=false",
        "--policy.chunk_size=15",
        "--policy.n_action_steps=15",
        "--eval.n_episodes=2",
        "--eval.batch_size=2",
        f"--output_dir={out}",
    ]
    env = {**os.environ, "MUJOCO_GL": "egl", "HF_HUB_OFFLINE": "1"}
    proc = subprocess.run(cmd, check=False, capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    info = json.loads((out / "eval_info.json").read_text())
    overall = info["overall"]
    assert overall["n_episodes"] == 2
    assert 0.0 <= overall["avg_sum_reward"] <= 1.0  # reward sums to the process score
    rows = [json.loads(line) for line in metrics.read_text().splitlines()]
    assert len(rows) >= 2
    assert {"is_success", "wrong_object", "near_miss", "process_score"} <= set(rows[0])
    summary = summarize(str(metrics))  # only the episodes lerobot-eval started and counted
    assert summary["n_episodes"] == 2
    assert abs(summary["avg_process_score"] - overall["avg_sum_reward"]) < 1e-6
