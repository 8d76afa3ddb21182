"""Every TAG type through LeRobot's own CLIs: ``lerobot-train`` a few steps on a dataset with
``_erased`` streams, then ``lerobot-eval`` of that checkpoint on tag_clutter with guidance on."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from lerobot.policies.factory import get_policy_class

from lerobot_tag.experiment.sensitivity import GROUNDING_RATIO, measure

from .dataset_helpers import write_dataset
from .test_train_cli import run_train

LEROBOT_EVAL = str(Path(sys.executable).with_name("lerobot-eval"))


@pytest.mark.slow
def test_lerobot_train_then_guided_lerobot_eval_on_tag_clutter(kit, tmp_path):
    root = write_dataset(tmp_path / "data", erased_storage="sidecar")
    result = run_train(
        root,
        tmp_path / "out",
        "--policy.counterfactual_prob=0.5",
        policy=(f"--policy.type={kit.type}", "--policy.model_size=tiny"),
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    ckpt = tmp_path / "out" / "checkpoints" / "000003" / "pretrained_model"
    assert json.loads((ckpt / "config.json").read_text())["type"] == kit.type
    assert "tag_counterfactual_swap" in (ckpt / "policy_preprocessor.json").read_text()
    policy = get_policy_class(kit.type).from_pretrained(ckpt)
    assert policy.config.counterfactual_prob == 0.5

    eval_dir = tmp_path / "eval"
    args = [
        LEROBOT_EVAL,
        f"--policy.path={ckpt}",
        "--policy.device=cpu",
        "--policy.guidance_scale=1.25",
        "--policy.uncond_mode=background",
        # a guider other than the default through LeRobot's parser (a draccus choice of the TAG config)
        "--policy.guider.type=apg",
        "--policy.guider.eta=0.5",
        "--env.type=tag_clutter",
        "--env.task=reach",
        "--env.image_size=64",
        "--env.episode_length=6",
        "--env.background=true",
        "--env.stream_cameras=[front]",
        "--eval.n_episodes=1",
        "--eval.batch_size=1",
        "--eval.use_async_envs=false",
        f"--output_dir={eval_dir}",
    ]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    ev = subprocess.run(args, capture_output=True, text=True, env=env, timeout=600, cwd=tmp_path)
    assert ev.returncode == 0, ev.stdout[-3000:] + ev.stderr[-3000:]
    info = json.loads((eval_dir / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 1
    assert torch.isfinite(torch.tensor(info["overall"]["avg_sum_reward"]))

    # lerobot-eval really runs the guided path: a mode whose stream the env does not render fails
    # with TAG's own message naming the missing key.
    erase = [a.replace("--policy.uncond_mode=background", "--policy.uncond_mode=erase") for a in args]
    erase[-1] = f"--output_dir={tmp_path / 'eval_erase'}"
    ev = subprocess.run(erase, capture_output=True, text=True, env=env, timeout=600, cwd=tmp_path)
    assert ev.returncode != 0 and "observation.images.front_erased" in ev.stdout + ev.stderr

    # The experiment's grounding check loads the checkpoint whatever its type, and guidance moves its chunk.
    sens = measure(str(ckpt), episodes=2, scales=(1.0, 2.0), modes=("background",))
    assert sens["policy_type"] == kit.type and sens["episodes"] == 2
    assert sens["guidance_change"]["background"]["1"] == pytest.approx(0.0, abs=1e-6)
    assert sens["guidance_change"]["background"]["2"] > 1e-4
    assert sens["grounds"] == (sens["instruction_change"] >= GROUNDING_RATIO * sens["chunk_norm"])
