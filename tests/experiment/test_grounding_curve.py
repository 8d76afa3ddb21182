"""The sensitivity ratio over training: which checkpoints it measures, how it resumes, and what the pages show."""

import json

import pytest

from lerobot_tag.experiment.bases import bases_section
from lerobot_tag.experiment.grounding import grounding_section
from lerobot_tag.experiment.grounding_curve import CURVE_FILE, measure_curve, training_checkpoints
from lerobot_tag.reporting import provenance

HEADER = {"run": "tag_pi05_prob0.1_seed1", "policy_type": "tag_pi05", "counterfactual_prob": 0.1, "train_seed": 1}
ENV = {"git": {"commit": "abc", "dirty": False}}


def _checkpoint(train_dir, step, weights=b"w"):
    d = train_dir / "checkpoints" / f"{step:06d}" / "pretrained_model"
    d.mkdir(parents=True, exist_ok=True)
    (d / "model.safetensors").write_bytes(weights + str(step).encode())
    (d / "train_config.json").write_text("{}")
    (d.parent / "training_state").mkdir(exist_ok=True)
    (d.parent / "training_state" / "training_step.json").write_text(f'{{"step": {step}}}')
    return d


class FakeMeasure:
    """Ratio step / 10000 at each checkpoint (its step read from the path); fails at ``fail_at``."""

    def __init__(self, fail_at=None):
        self.calls, self.fail_at = [], fail_at

    def __call__(self, ckpt):
        step = int(ckpt.parent.name)
        if step == self.fail_at:
            raise RuntimeError("interrupted")
        self.calls.append(step)
        return {"chunk_norm": 2.0, "instruction_change": 2.0 * step / 10000, "grounds": step >= 3000}


def test_training_checkpoints_are_the_numbered_ones_with_weights_by_step(tmp_path):
    for step in (2000, 1000, 10000):
        _checkpoint(tmp_path, step)
    (tmp_path / "checkpoints" / "003000" / "pretrained_model").mkdir(parents=True)  # being written: no weights
    (_checkpoint(tmp_path, 4000).parent / "training_state" / "training_step.json").unlink()  # weights, no state yet
    (tmp_path / "checkpoints" / "last").mkdir()
    assert [s for s, _ in training_checkpoints(tmp_path)] == [1000, 2000, 10000]
    assert training_checkpoints(tmp_path / "gone") == []


def test_curve_resumes_after_an_interruption_and_keeps_unchanged_points(tmp_path):
    train, path = tmp_path / "train", tmp_path / "results" / CURVE_FILE
    for step in (1000, 2000, 3000):
        _checkpoint(train, step)
    with pytest.raises(RuntimeError):
        measure_curve(path, HEADER, training_checkpoints(train), FakeMeasure(fail_at=2000), tmp_path, lambda: ENV)
    assert [p["step"] for p in json.loads(path.read_text())["points"]] == [1000]  # the finished point is kept
    again = FakeMeasure()
    curve = measure_curve(path, HEADER, training_checkpoints(train), again, tmp_path, lambda: ENV)
    assert again.calls == [2000, 3000]
    assert [p["instruction_change"] / p["chunk_norm"] for p in curve["points"]] == [0.1, 0.2, 0.3]
    assert curve["points"][0]["provenance"]["git"] == ENV["git"] and curve["run"] == HEADER["run"]
    assert curve["points"][0]["provenance"]["checkpoint"]["path"] == "train/checkpoints/001000/pretrained_model"
    # a finished curve is not measured again, even when older checkpoints are no longer on disk
    (train / "checkpoints" / "001000" / "pretrained_model" / "model.safetensors").unlink()
    idle = FakeMeasure()
    assert measure_curve(path, HEADER, training_checkpoints(train), idle, tmp_path, lambda: ENV) == curve
    assert idle.calls == []


def test_a_retrained_run_drops_the_old_training_s_points(tmp_path):
    train, path = tmp_path / "train", tmp_path / CURVE_FILE
    for step in (1000, 2000, 3000):
        _checkpoint(train, step)
    measure_curve(path, HEADER, training_checkpoints(train), FakeMeasure(), tmp_path, lambda: ENV)
    # retrained from scratch, stopped at 1000 steps so far: its 1000 differs, 2000 and 3000 are the old run's
    for step in (2000, 3000):
        (train / "checkpoints" / f"{step:06d}" / "pretrained_model" / "model.safetensors").unlink()
    _checkpoint(train, 1000, weights=b"retrained")
    again = FakeMeasure()
    curve = measure_curve(path, HEADER, training_checkpoints(train), again, tmp_path, lambda: ENV)
    assert again.calls == [1000] and [p["step"] for p in curve["points"]] == [1000]


def test_the_final_checkpoint_takes_its_sensitivity_result_instead_of_a_second_measurement(tmp_path):
    train = tmp_path / "train"
    for step in (1000, 2000):
        _checkpoint(train, step)
    header = {**HEADER, "episodes": 20, "first_episode_seed": 100000, "counterfactual_source": "render"}
    final_sha = provenance.checkpoint(train / "checkpoints" / "002000" / "pretrained_model", tmp_path)
    known = {
        "episodes": 20,
        "first_episode_seed": 100000,
        "counterfactual_source": "render",
        "chunk_norm": 4.0,
        "instruction_change": 1.6,
        "grounds": True,
        "provenance": {"status": "recorded", **final_sha, "git": {"commit": "earlier", "dirty": False}},
    }
    fake = FakeMeasure()
    curve = measure_curve(
        tmp_path / "a" / CURVE_FILE, header, training_checkpoints(train), fake, tmp_path, lambda: ENV, known
    )
    assert fake.calls == [1000]
    last = curve["points"][-1]
    assert (last["chunk_norm"], last["instruction_change"], last["grounds"]) == (4.0, 1.6, True)
    assert last["provenance"]["git"]["commit"] == "earlier" and last["provenance"]["from"] == "sensitivity.json"
    assert last["provenance"]["checkpoint"]["path"] == "train/checkpoints/002000/pretrained_model"
    # measured on other episodes, or of another checkpoint: measured again
    others = (
        {**known, "episodes": 10},
        {**known, "provenance": {"status": "recorded", "checkpoint": {"sha256": "0" * 64, "path": "x"}}},
    )
    for i, other in enumerate(others):
        fake = FakeMeasure()
        measure_curve(
            tmp_path / f"other{i}" / CURVE_FILE, header, training_checkpoints(train), fake, tmp_path, lambda: ENV, other
        )
        assert fake.calls == [1000, 2000]


def _write_curve(root, run, policy, prob, seed, values):
    (root / run).mkdir(parents=True, exist_ok=True)
    points = [
        {"step": 1000 * (i + 1), "chunk_norm": 2.0, "instruction_change": 2.0 * v, "grounds": v >= 0.3}
        for i, v in enumerate(values)
    ]
    (root / run / CURVE_FILE).write_text(
        json.dumps(
            {"run": run, "policy_type": policy, "counterfactual_prob": prob, "train_seed": seed, "points": points}
        )
    )


def _sensitivity(root, run, policy, prob, seed, ratio):
    (root / run).mkdir(parents=True, exist_ok=True)
    (root / run / "sensitivity.json").write_text(
        json.dumps(
            {
                "run": run,
                "policy_type": policy,
                "counterfactual_prob": prob,
                "train_seed": seed,
                "chunk_norm": 2.0,
                "instruction_change": 2.0 * ratio,
                "grounds": ratio >= 0.3,
            }
        )
    )


def _cell(root, run, policy, prob, scale, mode, successes):
    path = root / run / "d6" / ("w1.json" if scale == 1 else f"w{scale:g}_{mode}.json")
    path.parent.mkdir(parents=True, exist_ok=True)
    episodes = [
        {
            "episode_seed": i,
            "instruction": "go to the red block",
            "steps": 20,
            "is_success": i < successes,
            "wrong_object": False,
            "near_miss": False,
            "process_score": 0.5,
        }
        for i in range(10)
    ]
    path.write_text(
        json.dumps(
            {
                "run": run,
                "policy_type": policy,
                "counterfactual_prob": prob,
                "train_seed": 1,
                "setting": {"name": "d6"},
                "guidance_scale": scale,
                "uncond_mode": mode,
                "n_episodes": 10,
                "episodes": episodes,
            }
        )
    )


def test_pages_show_each_run_s_ratio_over_training_and_the_runs_without_one(tmp_path):
    pi0, pi05 = tmp_path / "pi0", tmp_path / "pi05"
    for root, policy, run in ((pi0, "tag_pi0", "prob0.1_seed1"), (pi05, "tag_pi05", "tag_pi05_prob0.1_seed1")):
        _cell(root, run, policy, 0.1, 1.0, None, 3)
        _cell(root, run, policy, 0.1, 1.25, "background", 4)
    _sensitivity(pi0, "prob0.1_seed1", "tag_pi0", 0.1, 1, 0.78)
    _sensitivity(pi05, "tag_pi05_prob0.1_seed1", "tag_pi05", 0.1, 1, 0.27)
    _write_curve(pi05, "tag_pi05_prob0.1_seed1", "tag_pi05", 0.1, 1, [0.07, 0.15, 0.27])
    image = tmp_path / "docs" / "images" / "results_bases.png"
    text = "\n".join(bases_section({"tag_pi0": pi0, "tag_pi05": pi05}, image, "images/results_bases.png"))
    assert "- tag_pi05_prob0.1_seed1: 0.07, 0.15, 0.27 (steps 1000, 2000, 3000)\n" in text
    assert "- no curve (training checkpoints gone before it was measured): prob0.1_seed1\n" in text
    assert "![sensitivity ratio over training, per run](images/results_bases_grounding.png)" in text
    assert (image.parent / "results_bases_grounding.png").is_file()
    # the base's own page lists it under its grounding table
    page = "\n".join(grounding_section(pi05, "lerobot-tag-experiment"))
    assert "The ratio at each checkpoint that training kept" in page
    assert "- tag_pi05_prob0.1_seed1: 0.07, 0.15, 0.27 (steps 1000, 2000, 3000)" in page
    # with no curve anywhere, neither the lines nor the plot
    (pi05 / "tag_pi05_prob0.1_seed1" / CURVE_FILE).unlink()
    text = "\n".join(bases_section({"tag_pi0": pi0, "tag_pi05": pi05}, image, "images/results_bases.png"))
    assert "| `d6` | tag_pi05 |" in text and "at each checkpoint that training kept" not in text
    assert "results_bases_grounding.png" not in text
