"""The whole loop through the CLIs, small: record -> lerobot-train (cut short, then resumed) ->
lerobot-eval cells -> report. The long runs of docs/results.md use the same commands."""

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

EXPERIMENT = str(Path(sys.executable).with_name("lerobot-tag-experiment"))


def run_experiment(tmp: Path, *extra: str) -> subprocess.CompletedProcess:
    args = [
        EXPERIMENT,
        f"--output_dir={tmp / 'out'}",
        f"--results_dir={tmp / 'results'}",
        f"--docs_path={tmp / 'docs' / 'results.md'}",
        f"--images_dir={tmp / 'docs' / 'images'}",
        "--num_episodes=4",
        "--seeds=[7]",
        "--counterfactual_probs=[0.5]",
        "--train.batch_size=4",
        "--train.save_freq=2",
        "--train.chunk_size=4",
        "--train.n_action_steps=4",
        "--train.num_workers=0",
        "--eval_episodes=2",
        "--eval_batch_size=2",
        "--eval_seed=1000",
        "--eval.grid_settings=[nominal]",
        "--eval.guidance_scales=[1.0,1.25,2.0]",
        "--eval.uncond_modes=[background,erase]",
        "--eval.suite_settings=[d6]",
        "--eval.suite_scales=[1.25]",
        *extra,
    ]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.run(args, check=False, capture_output=True, text=True, env=env, timeout=900, cwd=tmp)


@pytest.mark.slow
def test_experiment_loop_through_the_clis_resumes_and_reports(tmp_path):
    # A run cut short after 2 steps, ...
    first = run_experiment(tmp_path, "--stages=[record,train]", "--train.steps=2")
    assert first.returncode == 0, first.stdout[-3000:] + first.stderr[-3000:]
    train_dir = tmp_path / "out" / "train" / "prob0.5_seed7"
    assert (train_dir / "checkpoints" / "000002" / "pretrained_model" / "model.safetensors").is_file()

    # ... is resumed from its checkpoint to 4 steps, then evaluated and reported.
    second = run_experiment(tmp_path, "--train.steps=4", "--eval_workers=2")  # cells two at a time
    assert second.returncode == 0, second.stdout[-3000:] + second.stderr[-3000:]
    assert (train_dir / "checkpoints" / "000004" / "pretrained_model" / "model.safetensors").is_file()
    train_log = (tmp_path / "out" / "logs" / "train_prob0.5_seed7.log").read_text()
    assert "Resuming" in train_log or "resum" in train_log.lower()
    assert "lerobot-tag-record" not in second.stdout  # the dataset was kept

    results = sorted(p.relative_to(tmp_path / "results").as_posix() for p in (tmp_path / "results").glob("*/*/*.json"))
    assert results == [
        "prob0.5_seed7/d6/w1.25_background.json",
        "prob0.5_seed7/nominal/w1.25_background.json",
        "prob0.5_seed7/nominal/w1.25_erase.json",
        "prob0.5_seed7/nominal/w1.json",
        "prob0.5_seed7/nominal/w2_background.json",
        "prob0.5_seed7/nominal/w2_erase.json",
    ]
    cell = json.loads((tmp_path / "results" / "prob0.5_seed7" / "d6" / "w1.25_background.json").read_text())
    assert cell["n_episodes"] == 2 and len(cell["episodes"]) == 2
    assert cell["setting"]["num_distractors"] == 6 and cell["guidance_scale"] == 1.25
    assert cell["train_steps"] == 4
    # lerobot-eval's own success rate agrees with the env's per-episode metrics
    assert cell["lerobot_eval"]["pc_success"] == pytest.approx(100 * sum(e["is_success"] for e in cell["episodes"]) / 2)
    assert len({e["episode_seed"] for e in cell["episodes"]}) == 2
    # each cell names the checkpoint, training config and software it was evaluated with
    ckpt = train_dir / "checkpoints" / "000004" / "pretrained_model"
    source = cell["provenance"]
    assert source["status"] == "recorded"
    assert source["checkpoint"] == {
        "sha256": hashlib.sha256((ckpt / "model.safetensors").read_bytes()).hexdigest(),
        "path": "train/prob0.5_seed7/checkpoints/000004/pretrained_model",
    }
    assert source["train_config_sha256"] == hashlib.sha256((ckpt / "train_config.json").read_bytes()).hexdigest()
    assert set(source["software"]) == {"lerobot", "torch", "mujoco", "transformers", "lerobot_policy_tag"}
    assert all(source["software"].values()) and source["cpu"] and source["torch_threads"] >= 1

    # the sensitivity stage measured whether the run reads its instruction, from the same checkpoint
    sens_path = tmp_path / "results" / "prob0.5_seed7" / "sensitivity.json"
    sens = json.loads(sens_path.read_text())
    assert sens["provenance"]["checkpoint"] == source["checkpoint"] and sens["policy_type"] == "tag_pi0"
    assert sens["episodes"] == 20 and isinstance(sens["grounds"], bool) and sens["chunk_norm"] > 0
    # ... and at each checkpoint training kept; the last is the same checkpoint, so it measures the same ratio
    curve = json.loads((tmp_path / "results" / "prob0.5_seed7" / "sensitivity_curve.json").read_text())
    assert [p["step"] for p in curve["points"]] == [2, 4]
    assert curve["points"][1]["provenance"]["checkpoint"] == source["checkpoint"]
    assert curve["points"][1]["instruction_change"] == pytest.approx(sens["instruction_change"], rel=1e-5)

    report = (tmp_path / "docs" / "results.md").read_text()
    assert "## Does each run read its instruction?" in report and "| prob0.5_seed7 |" in report
    assert "### Guidance sweep: `nominal`" in report and "| `d6` |" in report
    assert (tmp_path / "docs" / "images" / "results_guidance_scale.png").is_file()
    assert f"| prob0.5_seed7 | 6 | `{source['checkpoint']['sha256'][:12]}` |" in report

    # Nothing is redone on a rerun.
    measured = sens_path.stat().st_mtime_ns
    third = run_experiment(tmp_path, "--train.steps=4", "--stages=[record,train,sensitivity,eval]")
    assert third.returncode == 0 and "$ " not in third.stdout, third.stdout[-2000:]
    assert sens_path.stat().st_mtime_ns == measured  # the same checkpoint is not measured twice
    assert json.loads((tmp_path / "results" / "prob0.5_seed7" / "sensitivity_curve.json").read_text()) == curve


@pytest.mark.slow
def test_inpainted_counterfactuals_train_on_telea_frames_and_evaluate_on_a_telea_background(tmp_path):
    """--counterfactual_source=telea: the same demonstrations with target masks, a byte-identical copy whose
    frame store holds Telea-inpainted erased frames (what training reads), and background cells evaluated with
    the env's inpainted background."""
    import numpy as np

    from lerobot_tag import naming
    from lerobot_tag.datasets import frame_store

    proc = run_experiment(
        tmp_path,
        "--counterfactual_source=telea",
        "--stages=[record,train,eval]",
        "--train.steps=2",
        "--eval.grid_settings=[]",
        "--eval.suite_settings=[nominal]",
        "--eval.suite_scales=[1.25]",
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    data = tmp_path / "out" / "data"
    recorded, inpainted = data / "nominal", data / "nominal_telea"
    erased = naming.erased_key("observation.images.front")
    assert naming.target_mask_key("observation.images.front") in frame_store.FrameStore(recorded).shapes
    for path in (recorded / "data").rglob("*.parquet"):  # the demonstrations, unchanged
        assert (inpainted / path.relative_to(recorded)).read_bytes() == path.read_bytes()
    exact, telea = frame_store.FrameStore(recorded), frame_store.FrameStore(inpainted)
    idx = list(range(8))
    assert not np.array_equal(exact.read(erased, [0] * 8, idx).numpy(), telea.read(erased, [0] * 8, idx).numpy())
    config = json.loads(
        (
            tmp_path
            / "out"
            / "train"
            / "prob0.5_seed7"
            / "checkpoints"
            / "000002"
            / "pretrained_model"
            / "train_config.json"
        ).read_text()
    )
    assert config["dataset"]["root"] == str(inpainted)
    cell = json.loads((tmp_path / "results" / "prob0.5_seed7" / "nominal" / "w1.25_background.json").read_text())
    assert cell["counterfactual_source"] == "telea" and cell["policy_type"] == "tag_pi0"
    log = tmp_path / "out" / "logs" / "eval" / "prob0.5_seed7" / "nominal_w1.25_background.log"
    assert (
        "--env.background_source=telea" in log.read_text().splitlines()[0]
        or "--env.background_source=telea" in proc.stdout
    )
