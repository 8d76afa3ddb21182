"""The attention report's data: one ``lerobot-tag-attention`` run folder joined with its experiment run's
cells, and the per-scene numbers (shares, excess over chance) every table of the report is built from."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..reporting.layout import cell_name
from ..reporting.provenance import checkpoint_sha
from ..reporting.pvalues import pval


@dataclass
class Run:
    path: Path
    config: dict
    scenes: dict[str, list[dict]]  # setting -> results by reset seed
    experiment_run: str | None = None
    cells: dict[str, dict[str, dict[int, dict]]] = field(default_factory=dict)  # setting -> cell -> seed -> ep

    @property
    def name(self) -> str:
        return self.experiment_run or self.path.name

    @property
    def guided_cell(self) -> str:
        return cell_name(self.config["guidance_scale"], self.config["uncond_mode"])


def load_run(path: Path, results_dir: Path) -> Run:
    config = json.loads((path / "run.json").read_text())
    scenes = {}
    for setting in config["settings"]:
        found = [json.loads(p.read_text()) for p in (path / setting).glob("seed*.json")]
        if found:
            scenes[setting] = sorted(found, key=lambda r: r["reset_seed"])
    run = Run(path, config, scenes, config.get("experiment_run") or find_experiment_run(config, results_dir))
    if run.experiment_run:
        for setting in scenes:
            for cell in ("w1", run.guided_cell):
                f = results_dir / run.experiment_run / setting / f"{cell}.json"
                found = json.loads(f.read_text()) if f.is_file() else None
                # only a cell of this very checkpoint: a retrained run's old cells are other episodes
                if found and checkpoint_sha(found) == config["policy_sha256"]:
                    run.cells.setdefault(setting, {})[cell] = {e["episode_seed"]: e for e in found["episodes"]}
    return run


def run_folders(attention_dir: Path) -> list[Path]:
    """The ``lerobot-tag-attention`` folders under ``attention_dir``, by name: an experiment's swap runs
    (``prob0.1_seed1``, ...) come before its baselines (``prob0_seed1``), so the first is the page's detailed run."""
    return sorted(p.parent for p in Path(attention_dir).glob("*/run.json"))


def find_experiment_run(config: dict, results_dir: Path) -> str | None:
    """The experiment run whose cells record this checkpoint's sha256."""
    for cell in sorted(results_dir.glob("*/*/w1.json")):
        if checkpoint_sha(json.loads(cell.read_text())) == config["policy_sha256"]:
            return cell.parent.parent.name
    return None


# --- numbers ---------------------------------------------------------------------------------------
def fmt_ci(mean: float, low: float, high: float, digits: int = 3) -> str:
    return f"{mean:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def fmt_p(p: float) -> str:
    """An exploratory p-value (its page's q-value beside it, :mod:`lerobot_tag.reporting.pvalues`)."""
    return pval(p, floor=1e-4)


def scene_values(scenes: list[dict], branch: str, key: str = "target", view: str = "all") -> np.ndarray:
    return np.array([s[branch][view][key] for s in scenes], dtype=float)


def target_margin(scenes: list[dict], branch: str) -> np.ndarray:
    return np.array([s[branch]["all"]["target"] - (s[branch]["all"]["top_distractor"] or 0.0) for s in scenes])


def chance_shares(scenes: list[dict]) -> np.ndarray:
    return np.array([s["chance"]["target"] for s in scenes])


def attention_map(scene: dict, branch: str, layer: int | None) -> np.ndarray:
    return np.asarray(scene[branch]["map"] if layer is None else scene[branch]["map_per_layer"][layer], dtype=float)


def excess(scene: dict, branch: str, layer: int | None = None) -> tuple[float, float]:
    """(target share - its chance, mean over distractors of share - chance) of one scene's map (all layers, or one).

    A distractor's chance is its own patch fraction, so the two are comparable whatever the objects' sizes."""
    m = attention_map(scene, branch, layer)
    total, p = m.sum(), len(m)

    def one(idx: list[int]) -> float:
        return float(m[idx].sum() / total - len(idx) / p)

    ds = [one(d) for d in scene["covered"]["distractors"]]
    return one(scene["covered"]["target"]), float(np.mean(ds)) if ds else float("nan")


def excesses(scenes: list[dict], branch: str, layer: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    e = np.array([excess(s, branch, layer) for s in scenes])
    return e[:, 0], e[:, 1]
