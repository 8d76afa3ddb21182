"""Provenance for the committed cells evaluated before it was recorded, so the report can tell them apart.

Only a run whose checkpoint is still at hand gets its checkpoint and training-config hashes (and only
when the file still has the sha256 it had, so a replaced checkpoint is never written into old cells);
the software, commit, CPU and threads of those evaluations were not captured, so they stay
``unrecorded``. Every other cell is marked ``unrecorded``. Cells that already carry a ``provenance``
are left as they are, so running it again changes nothing.

    python -m lerobot_tag.experiment.backfill
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

from ..reporting.provenance import UNRECORDED, checkpoint
from .commands import write_json_atomic


@dataclass(frozen=True)
class Known:
    """A run's checkpoint kept in this repository: its folder, its path under the experiment's
    output_dir when it was evaluated, the weights' sha256 it must still have, and why it is the one."""

    folder: str
    path: str
    sha256: str
    note: str


KNOWN = {
    "experiments/tag_clutter_10k/results": {
        "prob0.1_seed1": Known(
            "checkpoints/tag_pi0_tiny_reach",
            "train/prob0.1_seed1/checkpoints/010000/pretrained_model",
            "e11220f4b7f5ff2d04f0534c222870792bc9316c8078322f05145091a7ba4f93",
            "backfilled: checkpoints/tag_pi0_tiny_reach is this run's final checkpoint (checkpoints/README.md; "
            "its train_config.json names this run's output_dir, seed 1 and 10000 steps). Each cell was committed "
            "once and never changed, and nothing records a retrain of this seed; one or more cells from each of "
            "the five commits that added them (nominal/w1, d6/w8_black, layout/w1.25_background, lookalike/w1, "
            "lookalike/w1.25_background, near/w1.25_background) re-evaluated from it reproduce every episode "
            "exactly. The software, commit, CPU and torch threads were not captured at evaluation time.",
        ),
    },
}
UNRECORDED_NOTE = (
    "evaluated before provenance was recorded, from a checkpoint that was not kept (outputs/ is not "
    "committed): which checkpoint and software made it cannot be checked"
)
NOTES = {  # runs whose history says more than the general note
    ("experiments/tag_clutter_10k/results", "prob0.1_seed2"): UNRECORDED_NOTE
    + (
        ". This seed was trained twice: its lookalike grid comes from the retrain, its other settings from the "
        "first run (see config.yaml)."
    ),
    ("experiments/tag_clutter/results", "prob0.1_seed1"): (
        "evaluated before provenance was recorded. This run's 5000-step checkpoint was shipped as "
        "checkpoints/tag_pi0_tiny_reach from commit 8f6bb83 to a0d72e2 (model.safetensors sha256 "
        "b703ab955c678cc4b695c70511886cff108709255e1a7ebfbe2bce192093b097), but no cell has been checked against "
        "it, so none is credited to it."
    ),
}


def provenance_for(results_key: str, run: str, root: Path) -> dict:
    known = KNOWN.get(results_key, {}).get(run)
    if known is None:
        return {"status": UNRECORDED, "note": NOTES.get((results_key, run), UNRECORDED_NOTE)}
    found = checkpoint(root / known.folder, root)
    if found["checkpoint"]["sha256"] != known.sha256:
        raise SystemExit(
            f"{known.folder}/model.safetensors has sha256 {found['checkpoint']['sha256']}, not the "
            f"{known.sha256} that {run} was evaluated from; not backfilling it."
        )
    return {
        "status": "backfilled",
        "checkpoint": {"sha256": known.sha256, "path": known.path},
        "train_config_sha256": found["train_config_sha256"],
        "software": UNRECORDED,
        "git": UNRECORDED,
        "cpu": UNRECORDED,
        "torch_threads": UNRECORDED,
        "note": known.note,
    }


def backfill(results_dir: Path, root: Path = Path(".")) -> list[Path]:
    """Add ``provenance`` to each cell JSON under ``results_dir`` (relative to ``root``) that has none;
    returns the files written."""
    key = Path(results_dir).as_posix()
    written, by_run = [], {}
    for path in sorted((root / results_dir).glob("*/*/*.json")):
        cell = json.loads(path.read_text())
        if "provenance" in cell:
            continue
        if cell["run"] not in by_run:
            by_run[cell["run"]] = provenance_for(key, cell["run"], root)
        out = {}
        for k, v in cell.items():
            if k == "episodes":  # ahead of the long list, where a reader sees it
                out["provenance"] = by_run[cell["run"]]
            out[k] = v
        out.setdefault("provenance", by_run[cell["run"]])
        write_json_atomic(path, out)
        written.append(path)
    return written


if __name__ == "__main__":
    for results in sys.argv[1:] or ["experiments/tag_clutter_10k/results", "experiments/tag_clutter/results"]:
        print(f"{results}: {len(backfill(Path(results)))} cell(s) given a provenance")
