"""``accelerate launch`` of LeRobot's own ``lerobot-train`` with two CPU processes (gloo), per TAG type.

Each rank must run the swap on its own samples with its own decisions (LeRobot seeds every rank alike),
read the frame store in its own process, keep the swap rate at counterfactual_prob over all ranks, and
the checkpoint is written once. The ranks' decisions come from the swap step's own log
(``LEROBOT_TAG_SWAP_LOG``). ``--multi_gpu`` is what makes accelerate start N CPU processes: with
``--cpu`` it starts one, silently.
"""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from lerobot.policies.factory import get_policy_class

from lerobot_tag.counterfactual.swap import SWAP_LOG_ENV

from .dataset_helpers import write_dataset

ACCELERATE = str(Path(sys.executable).with_name("accelerate"))
LEROBOT_TRAIN = str(Path(sys.executable).with_name("lerobot-train"))
STEPS, BATCH, PROB = 6, 4, 0.5


def accelerate_train(kit_type: str, dataset_root: Path, output_dir: Path, swap_log: Path):
    args = [
        ACCELERATE,
        "launch",
        "--multi_gpu",
        "--num_processes=2",
        "--num_machines=1",
        "--mixed_precision=no",
        "--dynamo_backend=no",
        "--main_process_port=0",
        LEROBOT_TRAIN,
        "--dataset.repo_id=local/tag_test",
        f"--dataset.root={dataset_root}",
        f"--policy.type={kit_type}",
        "--policy.model_size=tiny",
        "--policy.device=cpu",
        "--policy.push_to_hub=false",
        "--policy.chunk_size=4",
        "--policy.n_action_steps=4",
        f"--policy.counterfactual_prob={PROB}",
        f"--steps={STEPS}",
        f"--batch_size={BATCH}",
        f"--save_freq={STEPS}",
        "--log_freq=1",
        "--num_workers=1",
        "--seed=1",
        "--wandb.enable=false",
        "--dataset.image_transforms.enable=true",
        f"--output_dir={output_dir}",
    ]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", SWAP_LOG_ENV: str(swap_log), "OMP_NUM_THREADS": "1"}
    # A rank that dies leaves the other waiting in gloo for 30 minutes: kill the whole group on timeout.
    proc = subprocess.Popen(
        args,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=output_dir.parent,
        start_new_session=True,
    )
    try:
        stdout, stderr = proc.communicate(timeout=600)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        stdout, stderr = proc.communicate()
        pytest.fail(f"accelerate launch did not finish in 600 s:\n{stdout[-2000:]}\n{stderr[-2000:]}")
    return subprocess.CompletedProcess(args, proc.returncode, stdout, stderr)


@pytest.mark.slow
def test_two_cpu_ranks_swap_independently_and_write_one_checkpoint(kit, tmp_path):
    root = write_dataset(tmp_path / "data", erased_storage="sidecar", episodes=4, frames=12)
    log = tmp_path / "swaps"
    result = accelerate_train(kit.type, root, tmp_path / "out", log)
    output = result.stdout[-3000:] + result.stderr[-3000:]
    assert result.returncode == 0, output
    assert "Effective batch size: 4 x 2 = 8" in result.stdout + result.stderr, output

    ranks = {r: [json.loads(line) for line in (log / f"swap-rank{r}.jsonl").read_text().splitlines()] for r in (0, 1)}
    assert sorted(p.name for p in log.iterdir()) == ["swap-rank0.jsonl", "swap-rank1.jsonl"]
    for r, steps in ranks.items():
        assert len(steps) == STEPS and all(s["rank"] == r and s["world_size"] == 2 for s in steps)
        assert all(len(s["swapped"]) == BATCH for s in steps)
        assert all(s["store_frames_transformed"] for s in steps)  # the dataset's transforms, found in each rank
    assert {s["pid"] for s in ranks[0]}.isdisjoint({s["pid"] for s in ranks[1]})  # two processes
    for a, b in zip(ranks[0], ranks[1], strict=True):  # each step: disjoint samples on the two ranks
        assert set(a["index"]).isdisjoint(b["index"])
    decisions = {r: [d for s in steps for d in s["swapped"]] for r, steps in ranks.items()}
    assert decisions[0] != decisions[1]  # not the same decisions on every rank
    rate = sum(decisions[0] + decisions[1]) / (2 * STEPS * BATCH)
    assert 0.25 < rate < 0.75, rate  # binomial(48, 0.5): +-3.5 sigma

    checkpoints = sorted((tmp_path / "out" / "checkpoints").iterdir())
    assert [p.name for p in checkpoints if p.name != "last"] == [f"{STEPS:06d}"]
    ckpt = checkpoints[0] / "pretrained_model"
    policy = get_policy_class(kit.type).from_pretrained(ckpt)  # strict load: one complete checkpoint
    assert policy.config.counterfactual_prob == PROB
    assert json.loads((checkpoints[0] / "training_state" / "training_step.json").read_text())["step"] == STEPS
