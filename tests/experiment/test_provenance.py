"""Cells name their source: the provenance a cell records, the report's refusal to pool cells of one run
from different checkpoints, the page's provenance table and the backfill of the committed cells."""

import hashlib
import json
import re
import subprocess
from pathlib import Path

import pytest

from lerobot_tag.experiment import backfill as bf
from lerobot_tag.experiment.cells import load_cells, pool
from lerobot_tag.experiment.report import provenance_section, write_report
from lerobot_tag.reporting import provenance

from .test_report import _cell

REPO = Path(__file__).resolve().parents[2]
NOTHING = " | ".join(["unrecorded"] * 6) + " |"  # a run's provenance row when nothing was recorded


def _checkpoint(folder: Path, weights: bytes = b"weights", config: bytes = b'{"seed": 1}\n') -> Path:
    folder.mkdir(parents=True)
    (folder / "model.safetensors").write_bytes(weights)
    (folder / "train_config.json").write_bytes(config)
    return folder


def _recorded(sha: str) -> dict:
    return {
        "status": "recorded",
        "checkpoint": {"sha256": sha, "path": "train/x/pretrained_model"},
        "train_config_sha256": "c" * 64,
        "software": {"lerobot": "0.6.1", "torch": "2.11.0"},
        "git": {"commit": "1234567890abcdef", "dirty": True},
        "cpu": "Some CPU",
        "torch_threads": 2,
    }


def test_collect_records_the_checkpoint_the_software_and_the_machine(tmp_path, monkeypatch):
    ckpt = _checkpoint(tmp_path / "out" / "train" / "prob0.1_seed1" / "checkpoints" / "000004" / "pretrained_model")
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    p = provenance.collect(ckpt, tmp_path / "out")
    assert p["status"] == "recorded"
    assert p["checkpoint"] == {
        "sha256": hashlib.sha256(b"weights").hexdigest(),
        "path": "train/prob0.1_seed1/checkpoints/000004/pretrained_model",
    }
    assert p["train_config_sha256"] == hashlib.sha256(b'{"seed": 1}\n').hexdigest()  # the raw bytes
    assert set(p["software"]) == {"lerobot", "torch", "mujoco", "transformers", "lerobot_policy_tag"}
    assert p["software"]["lerobot"].startswith("0.6.") and all(p["software"].values())
    assert re.fullmatch("[0-9a-f]{40}", p["git"]["commit"]) and isinstance(p["git"]["dirty"], bool)
    assert p["cpu"] and isinstance(p["cpu"], str)
    assert p["torch_threads"] == 1 and "OMP_NUM_THREADS=1" in p["torch_threads_how"]  # what the child gets
    # one environment() serves every cell of a stage
    env = provenance.environment()
    assert provenance.collect(ckpt, tmp_path / "out", env)["software"] == env["software"]


def test_git_outside_a_checkout_is_null(tmp_path):
    assert provenance.git_state(tmp_path) == {"commit": None, "dirty": None}


def test_a_changed_tracked_file_marks_the_checkout_dirty_and_warns_once_with_the_fix(tmp_path, caplog):
    def git(*args):
        return subprocess.run(["git", "-C", str(tmp_path), *args], check=True, capture_output=True, text=True)

    git("init", "-q")
    (tmp_path / "a.txt").write_text("a\n")
    git("add", "a.txt")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "a")
    head = git("rev-parse", "HEAD").stdout.strip()

    def warnings():
        return [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]

    (tmp_path / "untracked.txt").write_text("u\n")  # untracked files do not count
    with caplog.at_level("WARNING", logger=provenance.__name__):
        assert provenance.git_state(tmp_path)["dirty"] is False
        assert warnings() == []
        (tmp_path / "a.txt").write_text("b\n")
        assert provenance.git_state(tmp_path)["dirty"] is True
    assert len(warnings()) == 1 and head[:10] in warnings()[0] and "Commit or stash" in warnings()[0]


def test_report_refuses_one_runs_cells_from_two_checkpoints(tmp_path):
    a, b = "a" * 64, "b" * 64
    _cell(tmp_path, 0.1, 1, "d6", 1.0, None, 0.5, provenance=_recorded(a))
    _cell(tmp_path, 0.1, 1, "d6", 1.25, "background", 0.6, provenance=_recorded(b))
    with pytest.raises(ValueError) as err:
        write_report(tmp_path, tmp_path / "r.md", tmp_path / "img")
    msg = str(err.value)
    assert "prob0.1_seed1 on d6" in msg and a in msg and b in msg
    assert "prob0.1_seed1/d6/w1 from sha256 " + a in msg and "prob0.1_seed1/d6/w1.25_background from" in msg
    assert "Re-evaluate the stale cells" in msg and "remove them" in msg


def test_an_unrecorded_cell_never_matches_a_recorded_checkpoint(tmp_path):
    _cell(tmp_path, 0.1, 1, "d6", 1.0, None, 0.5, provenance=_recorded("a" * 64))
    _cell(tmp_path, 0.1, 1, "d6", 1.25, "background", 0.6)
    with pytest.raises(ValueError, match="prob0.1_seed1/d6/w1.25_background from an unrecorded checkpoint"):
        pool(load_cells(tmp_path))


def test_checkpoints_may_differ_between_settings_and_seeds(tmp_path):
    # seed 2 of the 10k recipe: one setting from a retrain, the others from the first run
    _cell(tmp_path, 0.1, 2, "d6", 1.0, None, 0.5, provenance=_recorded("a" * 64))
    _cell(tmp_path, 0.1, 2, "lookalike", 1.0, None, 0.5, provenance=_recorded("b" * 64))
    _cell(tmp_path, 0.1, 1, "d6", 1.0, None, 0.5)  # another seed, unrecorded
    _cell(tmp_path, 0.1, 3, "d6", 1.0, None, 0.5)
    cells = load_cells(tmp_path)
    assert len(pool(cells)) == 2
    table = "\n".join(provenance_section(cells))
    assert "| prob0.1_seed1 | 1 | " + NOTHING in table
    assert (
        "| prob0.1_seed2 | 2 | `aaaaaaaaaaaa` (1), `bbbbbbbbbbbb` (1) | `cccccccccccc` | lerobot 0.6.1, torch "
        "2.11.0 | `1234567890` (dirty) | Some CPU | 2 |"
    ) in table


def test_the_page_says_which_software_made_its_numbers(tmp_path):
    for scale in (1.0, 1.25):
        _cell(tmp_path, 0.1, 1, "d6", scale, "background", 0.5, provenance=_recorded("a" * 64))
    _cell(tmp_path, 0.0, 1, "d6", 1.0, None, 0.4)
    text = write_report(tmp_path, tmp_path / "r.md", tmp_path / "img")
    section = text[text.index("### Provenance") : text.index("### Settings")]
    assert (
        "| prob0.1_seed1 | 2 | `aaaaaaaaaaaa` | `cccccccccccc` | lerobot 0.6.1, torch 2.11.0 | `1234567890` "
        "(dirty) | Some CPU | 2 |"
    ) in section
    assert "| prob0_seed1 | 1 | " + NOTHING in section


def test_backfill_marks_known_and_unknown_runs_once(tmp_path, monkeypatch):
    ckpt = _checkpoint(tmp_path / "ckpt")
    sha = hashlib.sha256(b"weights").hexdigest()
    results = tmp_path / "res"
    for seed in (1, 2):
        _cell(results, 0.1, seed, "d6", 1.0, None, 0.5)
    before = (results / "prob0.1_seed1" / "d6" / "w1.json").read_text()
    monkeypatch.setattr(bf, "KNOWN", {"res": {"prob0.1_seed1": bf.Known("ckpt", "train/p", sha, "shipped")}})
    assert len(bf.backfill(Path("res"), tmp_path)) == 2
    one = json.loads((results / "prob0.1_seed1" / "d6" / "w1.json").read_text())
    assert one["provenance"] == {
        "status": "backfilled",
        "checkpoint": {"sha256": sha, "path": "train/p"},
        "train_config_sha256": hashlib.sha256(b'{"seed": 1}\n').hexdigest(),
        "software": "unrecorded",
        "git": "unrecorded",
        "cpu": "unrecorded",
        "torch_threads": "unrecorded",
        "note": "shipped",
    }
    assert list(one)[-2:] == ["provenance", "episodes"]  # ahead of the episodes
    assert {k: v for k, v in one.items() if k != "provenance"} == json.loads(before)  # nothing else changed
    two = json.loads((results / "prob0.1_seed2" / "d6" / "w1.json").read_text())
    assert two["provenance"]["status"] == "unrecorded" and two["provenance"]["note"]
    assert bf.backfill(Path("res"), tmp_path) == []  # idempotent
    text = "\n".join(provenance_section(load_cells(results)))
    assert f"| prob0.1_seed1 | 1 | `{sha[:12]}` (backfilled) |" in text
    assert "| prob0.1_seed2 | 1 | " + NOTHING in text

    # a checkpoint that no longer has the recorded sha256 is never written into old cells
    (results / "prob0.1_seed1" / "d6" / "w1.json").write_text(before)
    (ckpt / "model.safetensors").write_bytes(b"retrained")
    with pytest.raises(SystemExit, match="not backfilling"):
        bf.backfill(Path("res"), tmp_path)


def test_the_committed_cells_name_their_runs_kept_checkpoint():
    """Read-only: every committed cell carries a provenance; a cell that names a checkpoint names its run's kept one
    (a retrained run's cells are evaluated again), and only the shipped run's cells were backfilled."""
    kept = {
        "experiments/tag_clutter_10k/results": REPO / "checkpoints" / "tag_clutter_10k",
        "experiments/tag_clutter/results": None,
    }
    for results, kept_dir in kept.items():
        cells = load_cells(REPO / results)
        assert all("provenance" in c for c in cells)
        credited = {(c["run"], provenance.checkpoint_sha(c)) for c in cells if provenance.checkpoint_sha(c)}
        assert all(
            kept_dir and sha == provenance.sha256_file(kept_dir / run / "model.safetensors") for run, sha in credited
        )
        backfilled = {c["run"] for c in cells if c["provenance"].get("status") == "backfilled"}
        assert backfilled == ({"prob0.1_seed1"} if results in bf.KNOWN else set())
