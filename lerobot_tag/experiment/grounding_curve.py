"""Does a run learn to read its instruction, and when? The sensitivity ratio (experiment/sensitivity.py) at every
checkpoint that training kept, in ``<results_dir>/<run>/sensitivity_curve.json``.

A run below the threshold at its last step is either one that will never read its instruction or one still
learning to; the ratio over training helps tell the two apart, and so whether a longer schedule is worth its cost.
Each point names its checkpoint's sha256, so a retrain is measured again rather than mixed with the old one.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from ..reporting import provenance
from ..reporting.figures import save_figure
from . import commands

CURVE_FILE = "sensitivity_curve.json"
SAME_EPISODES = ("episodes", "first_episode_seed", "counterfactual_source")  # what must match to reuse a result


def training_checkpoints(train_dir: Path) -> list[tuple[int, Path]]:
    """(step, pretrained_model) of each finished numbered checkpoint under ``train_dir``, by step. LeRobot writes
    ``training_state/`` after the whole ``pretrained_model/``, so a checkpoint counts once its training step is
    saved: one that a running training is still writing is left for the next rerun."""
    ckpts = Path(train_dir) / "checkpoints"
    found = [p for p in ckpts.glob("*") if p.name.isdigit()] if ckpts.is_dir() else []
    done = [p for p in found if (p / "training_state" / "training_step.json").is_file()]
    return sorted((int(p.name), p / "pretrained_model") for p in done if commands.has_weights(p / "pretrained_model"))


def measure_curve(
    path: Path,
    header: dict,
    checkpoints: list[tuple[int, Path]],
    measure,
    output_dir: Path,
    environment: Callable[[], dict],
    known: dict | None = None,
) -> dict:
    """The curve in ``path`` brought up to date with ``checkpoints``: a step whose checkpoint is unchanged keeps its
    point, any other is measured with ``measure(pretrained_model) -> sensitivity result``. Each point records its
    own provenance (checkpoint, then ``environment()``: software, commit, machine; called only when a point is
    measured), since points of one curve may be measured in different sessions. The file is rewritten atomically
    after every point, so an interrupted stage resumes where it stopped.

    ``known`` is a result measured already (the run's ``sensitivity.json``): when its ``SAME_EPISODES`` fields match
    ``header``'s, the step whose checkpoint it names takes its numbers and software instead of measuring them
    again (the ratio does not depend on the guidance scales that the full measurement adds)."""
    from tqdm import tqdm

    old = json.loads(path.read_text()) if path.is_file() else {}
    points = {p["step"]: p for p in old.get("points", [])}
    hashed = [(step, ckpt, provenance.checkpoint(ckpt, output_dir)) for step, ckpt in checkpoints]
    todo = [
        (s, c, src)
        for s, c, src in hashed
        if provenance.checkpoint_sha(points.get(s, {})) != src["checkpoint"]["sha256"]
    ]
    changed = {s for s, _, _ in todo}
    if changed & points.keys():  # a kept step's checkpoint changed: another training, so keep only confirmed points
        on_disk = {s for s, _, _ in hashed}
        points = {s: p for s, p in points.items() if s in on_disk - changed}

    def curve() -> dict:
        return {**header, "points": sorted(points.values(), key=lambda p: p["step"])}

    same = known is not None and all(known.get(k) == header.get(k) for k in SAME_EPISODES)
    known_sha = provenance.checkpoint_sha(known) if same else None
    for step, ckpt, source in tqdm(todo, desc=f"sensitivity over training ({header['run']})", unit="ckpt"):
        if known_sha is not None and source["checkpoint"]["sha256"] == known_sha:
            result, measured = known, {**known["provenance"], **source, "from": "sensitivity.json"}
        else:
            result, measured = measure(ckpt), {"status": "recorded", **source, **environment()}
        points[step] = {
            "step": step,
            "chunk_norm": result["chunk_norm"],
            "instruction_change": result["instruction_change"],
            "grounds": result["grounds"],
            "provenance": measured,
        }
        commands.write_json_atomic(path, curve())
    return curve()


def load_curves(results_dir: Path) -> list[dict]:
    """Every run's curve under ``results_dir``, sorted by (policy type, prob, seed)."""
    curves = [json.loads(p.read_text()) for p in Path(results_dir).glob(f"*/{CURVE_FILE}")]
    return sorted(curves, key=lambda c: (c["policy_type"], -c["counterfactual_prob"], c["train_seed"]))


def ratios(curve: dict) -> list[tuple[int, float]]:
    return [(p["step"], p["instruction_change"] / p["chunk_norm"]) for p in curve["points"]]


def curve_lines(curves: list[dict]) -> list[str]:
    """One markdown bullet per run: its ratio at each kept step."""
    lines = []
    for c in curves:
        pts = ratios(c)
        if pts:
            lines.append(
                f"- {c['run']}: {', '.join(f'{r:.2f}' for _, r in pts)} (steps {', '.join(str(s) for s, _ in pts)})"
            )
    return lines


def plot_curves(curves: list[dict], path: Path, threshold: float) -> bool:
    """The ratio against the training step, one line per run (one colour per policy type), with the threshold."""
    curves = [c for c in curves if c["points"]]
    if not curves:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {t: f"C{i}" for i, t in enumerate(sorted({c["policy_type"] for c in curves}))}
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for c in curves:
        steps, values = zip(*ratios(c), strict=True)
        ax.plot(
            steps,
            values,
            marker="o",
            color=colours[c["policy_type"]],
            linestyle="-" if c["counterfactual_prob"] > 0 else "--",
            label=c["run"],
        )
    ax.axhline(threshold, color="gray", linestyle=":", label=f"threshold {threshold}")
    ax.set_xlabel("training step")
    ax.set_ylabel("distractor named / chunk norm")
    ax.set_title("Does the run read its instruction? (over training)")
    ax.legend(fontsize=7)
    save_figure(fig, path)
    return True
