"""The page's grounding table: whether each trained run reads its instruction, from the sensitivity stage's
``<results_dir>/<run>/sensitivity.json``.

A run that never learnt to read its instruction sits near chance whatever guidance does, and pooled with
runs that did, it drags every rate towards chance; the table names such runs so that a reader can tell a
weak method from a weak seed.
"""

from __future__ import annotations

import json
from pathlib import Path

from .grounding_curve import curve_lines, load_curves
from .sensitivity import GROUNDING_RATIO


def load_sensitivity(results_dir: Path) -> list[dict]:
    """Every run's sensitivity record under ``results_dir``, sorted by (policy type, prob, seed)."""
    records = [json.loads(p.read_text()) for p in Path(results_dir).glob("*/sensitivity.json")]
    return sorted(records, key=lambda r: (r["policy_type"], -r["counterfactual_prob"], r["train_seed"]))


def unmeasured_runs(records: list[dict], runs) -> list[str]:
    """The ``runs`` (names of runs with cells) that have no sensitivity record among ``records``."""
    return sorted(set(runs) - {r["run"] for r in records})


def grounding_section(results_dir: Path, command: str, runs: list[str] = ()) -> list[str]:
    """Markdown lines: one row per measured run, then the ``runs`` with cells but no measurement; a line with the
    command while none is measured."""
    title = "## Does each run read its instruction?"
    records = load_sensitivity(results_dir)
    unmeasured = unmeasured_runs(records, runs)
    missing = (
        [
            f"Not measured: {', '.join(unmeasured)} (no record: the sensitivity stage measures a run while its "
            "checkpoint exists; a run whose checkpoint was lost cannot be measured, since a retrain is another "
            "checkpoint than its cells').",
            "",
        ]
        if unmeasured
        else []
    )
    if not records:
        return [
            title,
            "",
            f"Not measured yet: `{command} --stages='[sensitivity,report]'` measures every trained run.",
            "",
            *missing,
        ]
    lines = [
        title,
        "",
        "For the first observation of 20 held-out reach scenes (3 distractors), the first action chunk with the "
        "instruction as given and with a distractor of the scene named instead, from the same noise (`python -m "
        "lerobot_tag.experiment.sensitivity`). A run reads its instruction when naming the distractor moves the "
        f"chunk by at least {GROUNDING_RATIO} of its norm. A run that does not is near chance whatever guidance does; "
        "its cells are pooled with the others' in this page's tables, so read the per-seed columns.",
        "",
        "| run | policy | counterfactual prob | seed | chunk norm | distractor named | ratio | reads it | checkpoint |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in records:
        sha = ((r.get("provenance") or {}).get("checkpoint") or {}).get("sha256")
        ratio = r["instruction_change"] / r["chunk_norm"]
        lines.append(
            f"| {r['run']} | {r['policy_type']} | {r['counterfactual_prob']:g} | {r['train_seed']} | "
            f"{r['chunk_norm']:.2f} | {r['instruction_change']:.2f} | {ratio:.2f} | "
            f"{'yes' if r['grounds'] else '**no**'} | {f'`{sha[:12]}`' if sha else 'unrecorded'} |"
        )
    curves = curve_lines(load_curves(results_dir))
    over_training = (
        ["", "The ratio at each checkpoint that training kept (`sensitivity_curve.json`):", "", *curves]
        if curves
        else []
    )
    return lines + over_training + ["", *missing]
