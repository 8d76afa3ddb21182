"""LeRobot's own ``lerobot-train`` with ``--policy.type=tag_pi0`` on a dataset written here."""

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.policies.factory import make_pre_post_processors

from lerobot_tag.policies.tag_pi0.modeling_tag_pi0 import TAGPI0Policy

from .dataset_helpers import write_dataset

LEROBOT_TRAIN = str(Path(sys.executable).with_name("lerobot-train"))


def run_train(dataset_root: Path, output_dir: Path, *extra: str) -> subprocess.CompletedProcess:
    args = [
        LEROBOT_TRAIN,
        "--dataset.repo_id=local/tag_test",
        f"--dataset.root={dataset_root}",
        "--policy.type=tag_pi0",
        "--policy.model_size=tiny",
        "--policy.device=cpu",
        "--policy.push_to_hub=false",
        "--policy.chunk_size=4",
        "--policy.n_action_steps=4",
        "--steps=3",
        "--batch_size=4",
        "--save_freq=3",
        "--log_freq=1",
        "--num_workers=0",
        "--wandb.enable=false",
        f"--output_dir={output_dir}",
        *extra,
    ]
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    return subprocess.run(args, capture_output=True, text=True, env=env, timeout=600, cwd=output_dir.parent)


@pytest.mark.parametrize("erased_storage", ["image", "sidecar"])
def test_lerobot_train_runs_tag_pi0_and_its_checkpoint_loads(tmp_path, erased_storage):
    """The erased stream as a LeRobot feature or in the frame store, which make_policy's dataset points at."""
    root = write_dataset(tmp_path / "data", erased_storage=erased_storage)
    result = run_train(root, tmp_path / "out", "--policy.counterfactual_prob=0.5")
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    ckpt = tmp_path / "out" / "checkpoints" / "000003" / "pretrained_model"
    policy = TAGPI0Policy.from_pretrained(ckpt)
    assert policy.config.type == "tag_pi0" and policy.config.counterfactual_prob == 0.5
    assert list(policy.config.image_features) == ["observation.images.front", "observation.images.wrist"]
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(ckpt))
    assert "tag_counterfactual_swap" in (ckpt / "policy_preprocessor.json").read_text()

    sample = LeRobotDataset("local/tag_test", root=root)[0]
    obs = {k: v for k, v in sample.items() if k.startswith("observation.")}
    obs["task"] = sample["task"]
    obs["observation.images.front_background"] = torch.zeros(3, 64, 64)  # what an env would provide
    action = post(policy.select_action(pre(obs)))
    assert action.shape == (1, 4) and torch.isfinite(action).all()


def test_lerobot_train_without_erased_streams_fails_with_a_clear_message(tmp_path):
    root = write_dataset(tmp_path / "data", with_erased=False, episodes=1)
    result = run_train(root, tmp_path / "out")
    assert result.returncode != 0
    assert "--policy.counterfactual_prob=0" in result.stdout + result.stderr
