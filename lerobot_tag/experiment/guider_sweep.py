"""The guider sweep's section of a results page: does a guidance variant keep TAG's gain at large w, or cut
wrong-object executions?

Each guider cell (``EvalPlan.guiders``, marked ``guider_sweep``) is compared with TAG's default rule at the same
w, uncond mode and checkpoint, scene by scene (training seed, episode seed, instruction), with the exact sign
test on the scenes that differ; every p-value is exploratory (the page's q-values beside them). The curves give
success against w per guider, with w = 1 (the same for every guider) first.
"""

from __future__ import annotations

from collections import defaultdict

from ..reporting.pvalues import pval
from .cells import paired, pool

RULE = "TAG (default)"


def _key(c: dict) -> tuple:
    return c["setting"]["name"], float(c["guidance_scale"]), c["uncond_mode"] if c["guidance_scale"] != 1 else None


def guider_section(guider_cells: list[dict], other_cells: list[dict]) -> list[str]:
    """Markdown lines; none while the sweep has no cells. ``other_cells``: the page's every other cell (the
    default rule's and w = 1 come from there)."""
    if not guider_cells:
        return []
    seeds = sorted({c["train_seed"] for c in guider_cells})
    rule = [
        c
        for c in other_cells
        if c["train_seed"] in seeds and c.get("interval", "all") == "all" and not c.get("guider_sweep")
    ]
    by_guider: dict[str, list[dict]] = defaultdict(list)
    for c in guider_cells:
        by_guider[c["guider"]].append(c)
    rule_by_key = defaultdict(list)
    for c in rule:
        rule_by_key[_key(c)].append(c)
    lines = [
        "## Guidance variants (exploratory)",
        "",
        f"The guider sweep on training seed(s) {', '.join(map(str, seeds))}: each guider (`--policy.guider`, "
        "docs/policy.md) against TAG's default rule at the same w and uncond mode, on the same scenes. `vs TAG`: "
        "scenes gained / lost against the default rule (exact sign test); the flags of each guider are in its cells' "
        "JSON (`guider_args`).",
        "",
        "| setting | w | guider | success % | wrong object % | vs TAG: success | vs TAG: wrong object |",
        "|---|---|---|---|---|---|---|",
    ]
    findings: dict[str, list[tuple[str, float, int, int, str]]] = defaultdict(list)
    for name, cells in sorted(by_guider.items()):
        for key in sorted({_key(c) for c in cells}):
            mine = [c for c in cells if _key(c) == key]
            theirs = [c for c in rule_by_key.get(key, []) if c["train_seed"] in {m["train_seed"] for m in mine}]
            g = pool(mine)[0]
            base = pool(theirs)[0] if theirs else None
            cols = []
            for metric in ("is_success", "wrong_object"):
                if base is None:
                    cols.append("-")
                    continue
                d = paired(base, g, metric)
                cols.append(f"+{d.gained} / -{d.lost} (p {pval(d.p_value)})")
                findings[metric].append((name, key[1], d.gained, d.lost, key[0]))
            lines.append(
                f"| `{key[0]}` | {key[1]:g} | {name} | {100 * g.rate('is_success'):.1f} | "
                f"{100 * g.rate('wrong_object'):.1f} | {cols[0]} | {cols[1]} |"
            )
    lines += ["", *_curves(by_guider, rule_by_key), ""]
    return lines


def _curves(by_guider: dict[str, list[dict]], rule_by_key: dict[tuple, list[dict]]) -> list[str]:
    """Success % against w per setting: TAG's rule and each guider (w = 1 is the same for all)."""
    settings = sorted({_key(c)[0] for cells in by_guider.values() for c in cells})
    scales = sorted({_key(c)[1] for cells in by_guider.values() for c in cells})
    out = ["Success % against w (seeds of the sweep; w = 1: no guidance):", ""]
    out += ["| setting | guider | w = 1 | " + " | ".join(f"w = {w:g}" for w in scales) + " |"]
    out += ["|---" * (len(scales) + 3) + "|"]
    seeds = {c["train_seed"] for cells in by_guider.values() for c in cells}
    for setting in settings:
        w1 = [
            c
            for k, cs in rule_by_key.items()
            if k[0] == setting and k[1] == 1.0
            for c in cs
            if c["train_seed"] in seeds
        ]
        base = f"{100 * pool(w1)[0].rate('is_success'):.1f}" if w1 else "-"
        rows = {RULE: {k[1]: cs for k, cs in rule_by_key.items() if k[0] == setting and k[1] != 1.0}}
        for name, cells in sorted(by_guider.items()):
            rows[name] = defaultdict(list)
            for c in cells:
                if _key(c)[0] == setting:
                    rows[name][_key(c)[1]].append(c)
        for name, at in rows.items():
            cells_at = [[c for c in at.get(w, []) if c["train_seed"] in seeds] for w in scales]
            vals = [f"{100 * pool(cs)[0].rate('is_success'):.1f}" if cs else "-" for cs in cells_at]
            out.append(f"| `{setting}` | {name} | {base} | " + " | ".join(vals) + " |")
    return out
