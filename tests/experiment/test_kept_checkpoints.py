"""Kept checkpoints: a finished run's weights are copied to ``checkpoints_dir`` (committed), and training and
evaluation use that copy first, so that a run trained in one session is evaluated in another after
``output_dir`` is gone."""

import hashlib
import logging
from pathlib import Path

from lerobot_tag.experiment import cli, commands
from lerobot_tag.reporting import provenance
from lerobot_tag.reporting.layout import TrainRun

from .test_provenance import _checkpoint


def _pretrained(folder: Path, weights: bytes = b"weights") -> Path:
    """test_provenance's checkpoint folder, with the policy config a pretrained_model folder also has."""
    (_checkpoint(folder, weights) / "config.json").write_text('{"type": "tag_pi0"}\n')
    return folder


def _config(tmp: Path, **kw) -> cli.ExperimentConfig:
    """A config writing under ``tmp``: one run (prob 0.1, seed 2) unless ``kw`` says otherwise."""
    return cli.ExperimentConfig(
        **{
            "output_dir": str(tmp / "out"),
            "results_dir": str(tmp / "results"),
            "docs_path": str(tmp / "results.md"),
            "images_dir": str(tmp / "images"),
            "seeds": [2],
            "counterfactual_probs": [0.1],
            **kw,
        }
    )


def test_archive_copies_the_folder_whole_and_never_leaves_a_partial_one(tmp_path):
    src = _pretrained(tmp_path / "run" / "pretrained_model")
    dest = commands.archive(src, tmp_path / "kept" / "prob0.1_seed2")
    assert sorted(p.name for p in dest.iterdir()) == ["config.json", "model.safetensors", "train_config.json"]
    assert (dest / "model.safetensors").read_bytes() == b"weights"
    assert not list((tmp_path / "kept").glob(".*partial"))
    # A second call keeps the first copy: the kept weights are what the committed cells were evaluated from.
    (src / "model.safetensors").write_bytes(b"retrained")
    assert (commands.archive(src, dest) / "model.safetensors").read_bytes() == b"weights"


def test_archive_replaces_a_copy_that_has_no_weights(tmp_path):
    src = _pretrained(tmp_path / "run" / "pretrained_model")
    dest = tmp_path / "kept" / "prob0.1_seed2"
    dest.mkdir(parents=True)
    (dest / "config.json").write_text("stale")
    commands.archive(src, dest)
    assert (dest / "model.safetensors").read_bytes() == b"weights"
    assert (dest / "config.json").read_text() == '{"type": "tag_pi0"}\n'


def test_checkpoint_prefers_the_kept_copy_and_falls_back_to_output_dir(tmp_path):
    run = TrainRun(0.1, 2)
    cfg = _config(tmp_path, checkpoints_dir=str(tmp_path / "kept"))
    trained = commands.final_checkpoint(cfg.train_dir(run), cfg.train.steps)
    assert cfg.checkpoint(run) == trained  # nothing kept yet
    _pretrained(tmp_path / "kept" / run.name)
    assert cfg.checkpoint(run) == tmp_path / "kept" / run.name
    assert _config(tmp_path).checkpoint(run) == trained  # without checkpoints_dir: output_dir only


def test_train_stage_skips_a_kept_run_without_calling_lerobot_train(tmp_path, monkeypatch, caplog):
    calls = []
    monkeypatch.setattr(commands, "train", lambda *a, **k: calls.append(a))
    cfg = _config(tmp_path, checkpoints_dir=str(tmp_path / "kept"), stages=["train"])
    _pretrained(tmp_path / "kept" / "prob0.1_seed2")
    with caplog.at_level(logging.INFO, logger=cli.logger.name):
        cli.experiment(cfg)  # LeRobot's parser.wrap takes a parsed config as it is
    assert calls == []
    assert "trained already" in caplog.text


def test_train_stage_keeps_what_it_trained(tmp_path, monkeypatch):
    cfg = _config(tmp_path, checkpoints_dir=str(tmp_path / "kept"), stages=["train"])
    run = cfg.runs[0]

    def fake_train(train_dir, steps, args, log):  # what lerobot-train leaves behind
        return _pretrained(commands.final_checkpoint(train_dir, steps), b"trained")

    monkeypatch.setattr(commands, "train", fake_train)
    cli.experiment(cfg)
    assert (tmp_path / "kept" / run.name / "model.safetensors").read_bytes() == b"trained"


def test_a_kept_checkpoint_is_recorded_by_its_own_path(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    kept = _pretrained(Path("checkpoints") / "exp" / "prob0.1_seed2")
    got = provenance.checkpoint(kept, tmp_path / "out")["checkpoint"]
    assert got == {"sha256": hashlib.sha256(b"weights").hexdigest(), "path": "checkpoints/exp/prob0.1_seed2"}
    inside = _pretrained(tmp_path / "out" / "train" / "r" / "pretrained_model")
    assert provenance.checkpoint(inside, tmp_path / "out")["checkpoint"]["path"] == "train/r/pretrained_model"
