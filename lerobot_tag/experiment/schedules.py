"""The guidance-schedule section of a results page: which denoising steps to guide, and at what scale.

Its cells come from ``EvalPlan.interval_settings`` (marked ``schedule_sweep``) and may cover fewer
training seeds than the main plan, so they are pooled apart from it: each (setting, training prob)
group takes the sweep's seeds, and borrows the main plan's every-step and w = 1 cells of those seeds
only. Each schedule is compared with every-step guidance at the same scale scene by scene (the same
training seed, episode seed and instruction), with the exact sign test on the scenes that differ.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

from ..reporting.pvalues import pval
from .cells import CellStats, paired, pool
from .plan import INTERVALS

BENCHMARKS = Path("benchmarks/results")
# The overhead benchmark's case for each schedule (benchmarks/guidance_overhead.py --schedules).
COST_CASES = {
    "all": "TAG background, cached",
    "first_half": "TAG background, first half",
    "second_half": "TAG background, second half",
    "middle": "TAG background, middle",
}
STEPS_NOTE = {
    "all": "every step",
    "first_half": "t in (0.5, 1]",
    "second_half": "t in (0, 0.5]",
    "middle": "t in (0.25, 0.75]",
}


def _group_cells(main: list[dict], sweep: list[dict]) -> dict[tuple, list[dict]]:
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for c in sweep:
        groups[c["setting"]["name"], c["counterfactual_prob"]].append(c)
    for (setting, prob), cells in groups.items():
        seeds = {c["train_seed"] for c in cells}
        modes = {c["uncond_mode"] for c in cells if c["guidance_scale"] != 1.0}
        scales = {c["guidance_scale"] for c in cells} | {1.0}
        have = {(c["train_seed"], c["guidance_scale"], c.get("interval", "all")) for c in cells}
        cells += [
            c
            for c in main
            if c["setting"]["name"] == setting
            and c["counterfactual_prob"] == prob
            and c["train_seed"] in seeds
            and c.get("interval", "all") == "all"
            and c["guidance_scale"] in scales
            and (c["guidance_scale"] == 1.0 or c["uncond_mode"] in modes)
            and (c["train_seed"], c["guidance_scale"], "all") not in have
        ]
    return groups


def schedule_section(main: list[dict], sweep: list[dict], costs: dict[str, str] | None = None) -> list[str]:
    """Markdown lines; empty without sweep cells. ``costs``: interval name -> its measured inference cost."""
    if not sweep:
        return []
    lines = [
        "## Guidance schedules (beyond the paper)",
        "",
        "Guidance on part of the denoising steps only (`--policy.guidance_interval=[t_lo,t_hi]`, flow time from "
        "1 = noise to 0; a step starting at t is guided when t_lo < t <= t_hi, the other steps take the cond "
        "velocity and skip the uncond branch). Success % [95% CI] per schedule and scale; `vs every step`: "
        "scenes gained / lost against every-step guidance at the same scale, exact sign-test p."
        + (
            " `inference cost`: time per action chunk against the plain policy (tag_pi0 tiny, chunk 10, CPU; "
            "`benchmarks/guidance_overhead.py --schedules`, its newest record in `benchmarks/results/`, with the "
            "commit and the load average it started at)."
            if costs
            else ""
        ),
        "",
    ]
    for (setting, prob), cells in sorted(_group_cells(main, sweep).items()):
        stats = pool(cells)
        by = {(s.scale, s.guided_steps): s for s in stats if s.scale != 1.0}
        plain = next((s for s in stats if s.scale == 1.0), None)
        scales = sorted({s.scale for s in by.values()})
        intervals = [i for i in INTERVALS if any(k[1] == i for k in by)]
        seeds = ", ".join(str(k) for k in sorted({c["train_seed"] for c in cells}))
        mode = next(s.mode for s in by.values())
        lines += [f"### `{setting}`, tag_pi0 (counterfactual_prob {prob:g}), `{mode}`, training seeds {seeds}", ""]
        if plain is not None:
            lines += [f"w = 1 (no guidance): {plain.fmt('is_success')} ({plain.n} episodes).", ""]
        cost_col = " | inference cost" if costs else ""
        head = " | ".join(f"w = {w:g} | vs every step" for w in scales)
        rule = "|---|" + "---|---|" * len(scales) + ("---|" if costs else "")
        lines += [f"| guided steps | {head}{cost_col} |", rule]
        for interval in intervals:
            row = [f"{interval} ({STEPS_NOTE[interval]})"]
            for w in scales:
                s, every = by.get((w, interval)), by.get((w, "all"))
                row.append(f"{s.fmt('is_success')}" if s else "not run")
                row.append(_versus(every, s) if s is not None and every is not None and interval != "all" else "")
            if costs:
                row.append(costs.get(interval, "not measured"))
            lines.append("| " + " | ".join(row) + " |")
        lines.append("")
    return lines


def _versus(every: CellStats, s: CellStats) -> str:
    p = paired(every, s, "is_success")
    return f"+{p.gained} / -{p.lost}, p = {pval(p.p_value)}"


def schedule_costs(results: Path = BENCHMARKS, policy_type: str = "tag_pi0", chunk_size: int = 10) -> dict[str, str]:
    """Each schedule's inference time against the plain policy, from the newest overhead-benchmark record
    of ``policy_type`` at the experiment's chunk size that timed every schedule; {} when there is none."""
    records = [
        json.loads(line)
        for f in sorted(results.glob("guidance_overhead*.jsonl"))
        for line in f.read_text().splitlines()
        if line.strip()
    ]
    records = [
        r
        for r in records
        if r.get("policy_type") == policy_type
        and r.get("chunk_size") == chunk_size
        and all(case in r["results"] for case in COST_CASES.values())
    ]
    if not records:
        return {}
    r = records[-1]
    source = f"{r['machine'].get('commit', '?')[:7]}, load {r['machine']['load_avg_1min']:.2f}"
    return {i: f"{r['results'][case]['ratio_vs_plain']:.2f}x ({source})" for i, case in COST_CASES.items()}
