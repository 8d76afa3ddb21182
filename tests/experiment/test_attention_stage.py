"""The experiment's attention stage: ``lerobot-tag-attention`` on every run with a checkpoint, into
``<attention_dir>/<run>``, again from scratch for a retrained run; and the report stage's attention page from every
folder there. The tool itself is replaced by a fake here; its real path is test_attention's."""

import json
import logging
from pathlib import Path

import pytest

from lerobot_tag import registry
from lerobot_tag.attention import cli as attention_cli
from lerobot_tag.attention import report as attention_report
from lerobot_tag.experiment import cli
from lerobot_tag.experiment import report as experiment_report
from lerobot_tag.guidance.adapter import TAGPolicyAdapter
from lerobot_tag.reporting import provenance

from .test_kept_checkpoints import _config as _kept_config
from .test_kept_checkpoints import _pretrained


def _config(tmp_path, **kw) -> cli.ExperimentConfig:
    return _kept_config(
        tmp_path,
        docs_path=str(tmp_path / "docs" / "results.md"),
        checkpoints_dir=str(tmp_path / "kept"),
        attention_dir=str(tmp_path / "attention"),
        seeds=[1, 2],
        counterfactual_probs=[0.1, 0.0],
        **kw,
    )


def _fake_attention(calls):
    def run_attention(cfg):  # what the tool leaves: run.json naming the checkpoint it measured
        calls.append(cfg)
        out = Path(cfg.output_dir)
        out.mkdir(parents=True, exist_ok=True)
        sha = provenance.sha256_file(Path(cfg.policy_path) / "model.safetensors")
        (out / "run.json").write_text(json.dumps({"policy_sha256": sha}))
        return out

    return run_attention


def test_every_run_with_a_checkpoint_is_measured_and_a_retrained_one_from_scratch(tmp_path, monkeypatch, caplog):
    cfg = _config(tmp_path, stages=["attention"], policy_types=["tag_pi0", "tag_smolvla"])
    for name in ("prob0.1_seed1", "prob0_seed1", "tag_smolvla_prob0.1_seed1"):
        _pretrained(tmp_path / "kept" / name)
    calls = []
    monkeypatch.setattr(attention_cli, "run_attention", _fake_attention(calls))
    with caplog.at_level(logging.WARNING, logger=cli.logger.name):
        cli.experiment(cfg)
    # seed 2 has no checkpoint; tag_smolvla has an attention layout, so its run is measured too
    assert [c.experiment_run for c in calls] == ["prob0.1_seed1", "prob0_seed1", "tag_smolvla_prob0.1_seed1"]
    for call in (calls[0], calls[2]):
        run = call.experiment_run
        assert call.policy_path == str(tmp_path / "kept" / run)
        assert (call.settings, call.num_scenes, call.first_seed) == (["d6", "near"], 100, cfg.eval_seed)
        assert call.output_dir == str(tmp_path / "attention" / run)
    assert "no attention capture" not in caplog.text

    done = tmp_path / "attention" / "prob0.1_seed1" / "d6" / "seed100000.json"
    done.parent.mkdir(parents=True)
    done.write_text("{}")
    cli.experiment(cfg)
    assert done.is_file()  # the same checkpoint: its finished scenes are kept (the tool resumes)

    (tmp_path / "kept" / "prob0.1_seed1" / "model.safetensors").write_bytes(b"retrained")
    cli.experiment(cfg)
    assert not done.exists()  # another checkpoint: measured again from scratch


def test_a_type_without_an_attention_layout_is_skipped_with_a_warning(tmp_path, monkeypatch, caplog):
    """A TAG type whose policy keeps the adapter's default tag_attention_layout (it cannot be measured)."""
    smolvla = registry.get("tag_smolvla").policy_cls
    monkeypatch.setattr(smolvla, "tag_attention_layout", TAGPolicyAdapter.tag_attention_layout)
    cfg = _config(tmp_path, stages=["attention"], policy_types=["tag_pi0", "tag_smolvla"])
    for name in ("prob0.1_seed1", "tag_smolvla_prob0.1_seed1"):
        _pretrained(tmp_path / "kept" / name)
    calls = []
    monkeypatch.setattr(attention_cli, "run_attention", _fake_attention(calls))
    with caplog.at_level(logging.WARNING, logger=cli.logger.name):
        cli.experiment(cfg)
    assert [c.experiment_run for c in calls] == ["prob0.1_seed1"]
    assert "skipping the attention of tag_smolvla_prob0.1_seed1: tag_smolvla has no attention capture" in caplog.text


def test_the_report_stage_writes_the_attention_page_from_every_folder_swap_runs_first(tmp_path, monkeypatch):
    cfg = _config(tmp_path, stages=["report"])
    for name in ("prob0_seed1_retrain", "prob0_seed2", "prob0.1_seed1"):
        (tmp_path / "attention" / name).mkdir(parents=True)
        (tmp_path / "attention" / name / "run.json").write_text("{}")
    pages = []
    monkeypatch.setattr(experiment_report, "write_report", lambda *a: None)
    monkeypatch.setattr(attention_report, "write_report", lambda *a: pages.append(a))
    cli.experiment(cfg)
    ((folders, output, images, results, command),) = pages
    assert [f.name for f in folders] == ["prob0.1_seed1", "prob0_seed1_retrain", "prob0_seed2"]
    assert output == tmp_path / "docs" / "attention.md" and results == tmp_path / "results"
    assert command.startswith("python -m lerobot_tag.attention.report ") and str(folders[0]) in command
    # the command the page prints writes it where this stage did (not into the report's default, beside the run)
    assert command.endswith(f" --output {output} --images {images} --results {results}")


def test_an_inpainted_arm_is_refused_an_attention_dir_with_the_fix(tmp_path):
    with pytest.raises(ValueError, match="leave attention_dir empty"):
        _config(tmp_path, counterfactual_source="telea")
