"""The eval stage runs ``eval_workers`` cells at once (each its own lerobot-eval process), keeps every finished
cell when one fails, and evaluates on a rerun only the cells without a JSON from the run's current checkpoint.
``commands.evaluate`` is replaced by a fake here; the real lerobot-eval path with two workers is test_loop_cli's."""

import json
import threading
import time
from pathlib import Path

import pytest

from lerobot_tag.experiment import cli, commands
from lerobot_tag.reporting import provenance

from .test_kept_checkpoints import _config, _pretrained

CELLS = {"w1", "w1.25_background", "w1.25_erase", "w2_background", "w2_erase"}
GRID = {
    "grid_settings": ["nominal"],
    "guidance_scales": [1.0, 1.25, 2.0],
    "uncond_modes": ["background", "erase"],
    "suite_settings": [],
}


def _experiment(tmp_path, workers: int) -> cli.ExperimentConfig:
    cfg = _config(
        tmp_path,
        checkpoints_dir=str(tmp_path / "kept"),
        stages=["eval"],
        eval_workers=workers,
        eval_episodes=2,
        eval=cli.EvalPlan(**GRID),
    )
    _pretrained(tmp_path / "kept" / cfg.runs[0].name)
    return cfg


def _fake_evaluate(on_call):
    def evaluate(checkpoint, eval_dir, env_args, policy_args, n_episodes, batch_size, seed, log):
        on_call(eval_dir.name)
        episodes = [
            {
                "episode_seed": seed + i,
                "instruction": "go to the red block",
                "steps": 3,
                "is_success": True,
                "wrong_object": False,
                "near_miss": False,
                "process_score": 1.0,
            }
            for i in range(n_episodes)
        ]
        info = {"overall": {"pc_success": 100.0, "avg_sum_reward": 1.0, "n_episodes": n_episodes}}
        return info, episodes

    return evaluate


def _cells(cfg) -> list[str]:
    return sorted(p.stem for p in Path(cfg.results_dir).glob("*/*/*.json"))


def test_cells_run_concurrently_up_to_eval_workers(tmp_path, monkeypatch):
    cfg = _experiment(tmp_path, workers=2)
    lock, running, peak = threading.Lock(), [0], [0]
    two_at_once = threading.Event()  # set only if two cells are evaluated at the same time

    def on_call(name):
        with lock:
            running[0] += 1
            peak[0] = max(peak[0], running[0])
            if running[0] == 2:
                two_at_once.set()
        two_at_once.wait(timeout=10)  # the first cell waits for a second one to start beside it
        with lock:
            running[0] -= 1

    monkeypatch.setattr(commands, "evaluate", _fake_evaluate(on_call))
    cli.experiment(cfg)
    assert peak[0] == 2
    assert _cells(cfg) == sorted(CELLS)
    cell = json.loads((tmp_path / "results" / "prob0.1_seed2" / "nominal" / "w2_erase.json").read_text())
    assert cell["guidance_scale"] == 2.0 and cell["uncond_mode"] == "erase" and cell["n_episodes"] == 2


def test_a_failed_cell_keeps_the_finished_ones_and_a_rerun_does_only_the_rest(tmp_path, monkeypatch):
    cfg = _experiment(tmp_path, workers=1)  # one at a time: which cells finished before the failure is known
    calls = []

    def fail_on_third(name):
        calls.append(name)
        if len(calls) == 3:
            raise SystemExit(f"{name}: lerobot-eval failed")

    monkeypatch.setattr(commands, "evaluate", _fake_evaluate(fail_on_third))
    with pytest.raises(SystemExit, match="lerobot-eval failed"):
        cli.experiment(cfg)
    assert len(calls) == 3  # the cells after the failure were not started
    assert len(_cells(cfg)) == 2 and calls[2] not in _cells(cfg)
    assert not list(tmp_path.rglob("*.json.tmp"))

    again = []
    monkeypatch.setattr(commands, "evaluate", _fake_evaluate(again.append))
    cli.experiment(cfg)
    assert sorted(again) == sorted(CELLS - set(calls[:2]))  # the failed cell and those never started
    assert _cells(cfg) == sorted(CELLS)


def test_a_cell_running_beside_a_failed_one_finishes_and_keeps_its_json(tmp_path, monkeypatch):
    cfg = _experiment(tmp_path, workers=2)
    calls, second_started, failed = [], threading.Event(), threading.Event()

    def first_fails_while_second_runs(name):
        calls.append(name)
        if len(calls) == 1:
            assert second_started.wait(timeout=10)
            failed.set()
            raise SystemExit(f"{name}: lerobot-eval failed")
        second_started.set()
        assert failed.wait(timeout=10)  # still running when the first cell fails ...
        time.sleep(0.5)  # ... and finishing after it

    monkeypatch.setattr(commands, "evaluate", _fake_evaluate(first_fails_while_second_runs))
    with pytest.raises(SystemExit, match="lerobot-eval failed"):
        cli.experiment(cfg)
    assert len(calls) == 2  # nothing started after the failure
    assert _cells(cfg) == [calls[1]]


def test_eval_workers_below_one_is_refused_with_the_fix(tmp_path):
    with pytest.raises(ValueError, match="eval_workers must be at least 1"):
        _config(tmp_path, eval_workers=0)


def test_a_retrained_run_has_its_cells_from_the_old_checkpoint_evaluated_again(tmp_path, monkeypatch):
    cfg = _experiment(tmp_path, workers=1)
    monkeypatch.setattr(commands, "evaluate", _fake_evaluate(lambda name: None))
    cli.experiment(cfg)
    again = []
    monkeypatch.setattr(commands, "evaluate", _fake_evaluate(again.append))
    cli.experiment(cfg)
    assert again == []  # same checkpoint: nothing to do

    run_dir = tmp_path / "results" / "prob0.1_seed2" / "nominal"
    unrecorded = json.loads((run_dir / "w1.json").read_text())
    unrecorded["provenance"] = {"status": "unrecorded"}  # as the cells from before provenance was recorded
    (run_dir / "w1.json").write_text(json.dumps(unrecorded))
    cli.experiment(cfg)
    assert again == ["w1"]  # a cell that cannot be shown to come from this checkpoint

    again.clear()
    weights = tmp_path / "kept" / cfg.runs[0].name / "model.safetensors"
    weights.write_bytes(b"retrained")  # the run trained again: a new checkpoint in the same place
    cli.experiment(cfg)
    assert sorted(again) == sorted(CELLS)
    retrained = provenance.sha256_file(weights)
    assert {provenance.checkpoint_sha(json.loads(p.read_text())) for p in run_dir.glob("*.json")} == {retrained}
