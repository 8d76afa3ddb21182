"""LeRobot's own ``lerobot-train`` with ``--policy.type=tag_pi0`` on a dataset written here."""

import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.policies.factory import make_pre_post_processors
from lerobot.processor import PolicyProcessorPipeline

from lerobot_tag.counterfactual import CounterfactualSwapProcessorStep
from lerobot_tag.policies.common.convert import ConvertConfig
from lerobot_tag.policies.tag_pi0.modeling_tag_pi0 import TAGPI0Policy

from .dataset_helpers import write_dataset
from .helpers import CHUNK, make_config, make_policy, raw_observation, write_base_checkpoint

LEROBOT_TRAIN = str(Path(sys.executable).with_name("lerobot-train"))


TINY_PI0 = ("--policy.type=tag_pi0", "--policy.model_size=tiny")


def run_train(
    dataset_root: Path, output_dir: Path, *extra: str, policy: tuple[str, ...] = TINY_PI0
) -> subprocess.CompletedProcess:
    args = [
        LEROBOT_TRAIN,
        "--dataset.repo_id=local/tag_test",
        f"--dataset.root={dataset_root}",
        *policy,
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


def test_a_pipeline_without_the_swap_step_is_refused_in_training(kit):
    """What lerobot-train builds from a base checkpoint's preprocessor: no swap, so no calibration."""
    policy = make_policy(kit=kit)
    batch = raw_observation(4)
    batch["action"] = torch.zeros(4, CHUNK, 4)
    pre, _ = kit.make_processors(policy.config)
    without = PolicyProcessorPipeline(
        steps=[s for s in pre.steps if not isinstance(s, CounterfactualSwapProcessorStep)],
        to_transition=pre.to_transition,
        to_output=pre.to_output,
    )
    policy.train()
    with pytest.raises(ValueError, match=kit.convert_module.replace(".", r"\.")):
        policy.forward(without(dict(batch)))
    loss, _ = policy.forward(pre(dict(batch)))
    assert torch.isfinite(loss)


def test_a_converted_base_checkpoint_fine_tunes_with_the_swap(kit, tmp_path):
    """Base weights -> TAG checkpoint with the TAG processors -> lerobot-train --policy.path,
    swapping erased frames from the new dataset's frame store."""
    source = make_policy(seed=3, kit=kit)
    (tmp_path / "base").mkdir()
    write_base_checkpoint(source, tmp_path / "base", kit)
    # 0 in normalized space is 3 under mean/std, min/max and quantiles alike (pi05 uses quantiles)
    spread = {"mean": 3.0, "std": 2.0, "min": 1.0, "max": 5.0, "q01": 1.0, "q99": 5.0}
    stats = {k: {s: torch.full((4,), v) for s, v in spread.items()} for k in ("action", "observation.state")}
    base_pre, base_post = kit.make_processors(source.config, dataset_stats=stats)  # as the base run saved them
    base_pre.save_pretrained(tmp_path / "base")
    base_post.save_pretrained(tmp_path / "base")
    convert = importlib.import_module(kit.convert_module).convert
    out = convert(ConvertConfig(str(tmp_path / "base"), str(tmp_path / "tag")), config=make_config(kit))
    assert json.loads((out / "config.json").read_text())["type"] == kit.type
    _, post = make_pre_post_processors(make_config(kit), pretrained_path=str(out))
    assert torch.allclose(post(torch.zeros(1, 4)), torch.full((1, 4), 3.0))  # the base's stats, kept
    assert "tag_counterfactual_swap" in (out / "policy_preprocessor.json").read_text()
    converted = kit.policy_cls.from_pretrained(out)
    assert all(torch.equal(v, converted.state_dict()[k]) for k, v in source.state_dict().items())

    root = write_dataset(tmp_path / "data", erased_storage="sidecar")
    result = run_train(root, tmp_path / "out", "--policy.counterfactual_prob=1.0", policy=(f"--policy.path={out}",))
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert (tmp_path / "out" / "checkpoints" / "000003" / "pretrained_model" / "model.safetensors").is_file()
