"""Two arms of the experiment side by side: the same recipe with another source of counterfactual images.

The exact arm (``experiments/tag_clutter_10k``) swaps in rendered erased frames and guides with the rendered
background; an inpainted arm (``experiments/tag_clutter_10k_telea``) swaps in the recorded target masks
inpainted by OpenCV and guides with the first frame inpainted, as a real robot would. Both train the same
seeds on the same demonstrations and evaluate the same held-out scenes, so every cell is compared seed by
seed and scene by scene (training seed, episode seed, instruction), with the exact sign test on the scenes
whose outcome differs. TAG's two gains are measured within each arm against the same references: guidance
(each guided cell against the arm's own w = 1) and the swap (the arm's w = 1 against the baseline, which
never reads a counterfactual and so belongs to both arms).
"""

from __future__ import annotations

from pathlib import Path

from .cells import CellStats, load_cells, pool, versus


def _by_cell(cells: list[dict]) -> dict[tuple, dict[int, dict]]:
    """(setting, prob, scale, mode) -> training seed -> cell, every-step cells only."""
    out: dict[tuple, dict[int, dict]] = {}
    for c in cells:
        if c.get("interval", "all") != "all" or c.get("guider_sweep"):
            continue
        mode = c["uncond_mode"] if c["guidance_scale"] != 1.0 else None
        key = (c["setting"]["name"], c["counterfactual_prob"], c["guidance_scale"], mode)
        out.setdefault(key, {})[c["train_seed"]] = c
    return out


def _one(cells: list[dict]) -> CellStats | None:
    return pool(cells)[0] if cells else None


def _pct(s: CellStats | None) -> str:
    return "-" if s is None else f"{100 * s.rate('is_success'):.0f}"


def arm_section(exact_dir: Path, other_dir: Path, label: str, command: str) -> list[str]:
    """Markdown lines comparing the arm in ``other_dir`` with the exact arm in ``exact_dir``; a line saying how to
    run it while ``other_dir`` holds no cells."""
    title = f"## Inpainted counterfactuals ({label}) against exact ones"
    if not any(Path(other_dir).glob("*/*/*.json")):
        return [
            title,
            "",
            f"Not evaluated yet: `{command}` trains and evaluates the arm (results in `{other_dir}`).",
            "",
        ]
    # Every every-step cell counts, the guidance-schedule sweep's too (its w = 2 on near, for one).
    e_cells, o_cells = _by_cell(load_cells(Path(exact_dir))), _by_cell(load_cells(Path(other_dir)))
    lines = [
        title,
        "",
        f"The same recipe, demonstrations and held-out scenes as the exact arm, with the swap's erased frames made "
        f"from the recorded target masks (dilated 5x5, inpainted by {label}) and guidance from the first frame "
        f"with every block and the robot inpainted (`--env.background_source`), as a real robot would have them "
        f"(`{other_dir}`). Success % per training seed; `{label} vs exact`: scenes the {label} arm gained / lost "
        "against the exact arm (same seed, episode seed and instruction), exact sign-test p. `guidance`: the "
        "cell against its own arm's w = 1; `swap`: the arm's w = 1 against the baseline (prob 0, shared).",
        "",
        f"| setting | cell | seed | exact | {label} | {label} vs exact | guidance: exact | guidance: {label} |",
        "|---|---|---|---|---|---|---|---|",
    ]
    swap_lines = []
    keys = sorted((k for k in o_cells if k[1] > 0), key=lambda k: (k[0] != "nominal", k[0], k[2], k[3] or ""))
    for setting, prob, scale, mode in keys:
        w1 = (setting, prob, 1.0, None)
        seeds = sorted(o_cells[(setting, prob, scale, mode)])
        name = "w = 1" if scale == 1.0 else f"w = {scale:g}, {mode}"
        for seed in [*seeds, "all"] if len(seeds) > 1 else seeds:  # a pooled row only over several seeds
            use = seeds if seed == "all" else [seed]
            both = [s for s in use if s in e_cells.get((setting, prob, scale, mode), {})]

            def arm(cells: dict, key: tuple, which: list) -> CellStats | None:
                return _one([cells[key][s] for s in which if s in cells.get(key, {})])

            ex, ot = arm(e_cells, (setting, prob, scale, mode), both), arm(o_cells, (setting, prob, scale, mode), use)
            ex_shown = arm(e_cells, (setting, prob, scale, mode), use)
            guidance = (
                ("", "")
                if scale == 1.0
                else (versus(arm(e_cells, w1, use), ex_shown), versus(arm(o_cells, w1, use), ot))
            )
            seed_label = f"{len(use)} seeds" if seed == "all" else str(seed)
            if seed == "all" and len(both) < len(use):  # the exact arm lacks some of them: say which it has
                seed_label += f" (exact: {', '.join(map(str, both)) or 'none'})"
            lines.append(
                f"| `{setting}` | {name} | {seed_label} | {_pct(ex_shown)} | {_pct(ot)} | {versus(ex, ot)} | "
                f"{guidance[0]} | {guidance[1]} |"
            )
            if scale == 1.0:
                base = (setting, 0.0, 1.0, None)
                swap_lines.append(
                    f"| `{setting}` | {seed_label} | {_pct(arm(e_cells, base, use))} | "
                    f"{versus(arm(e_cells, base, use), ex_shown)} | {versus(arm(e_cells, base, use), ot)} |"
                )
    lines.append("")
    if swap_lines:
        lines += [
            "The swap's effect on unguided success (w = 1 against the baseline, prob 0):",
            "",
            f"| setting | seed | baseline | exact vs baseline | {label} vs baseline |",
            "|---|---|---|---|---|",
            *swap_lines,
            "",
        ]
    return lines
