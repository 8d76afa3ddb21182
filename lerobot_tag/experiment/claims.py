"""The paper's claims checked against the pooled cells: per setting in full, and in brief across settings.

The wording is computed from the numbers (a difference is called one only when the 95% intervals
are apart), so the page says what the evaluations show, whichever way that goes.
"""

from __future__ import annotations

from ..reporting.pvalues import pval
from .cells import CellStats, apart, overlap, paired, pct, points, settings_of

STATIC_MODES = ("background", "black")
REALTIME_MODES = ("erase", "gray_mask", "black_mask")
PAPER_BEST_SCALE = 1.25


def _unmatched(base: CellStats, tag: CellStats, policy: str) -> str:
    """A note when two arms' cells pool different training seeds (seeds differ more than arms may)."""
    if base.seeds == tag.seeds:
        return ""
    return f"; unmatched training seeds: baseline {list(base.seeds)}, {policy} {list(tag.seeds)}"


def _best(cells: list[CellStats], modes) -> CellStats | None:
    """The most successful of the cells guided with one of ``modes``."""
    return max((s for s in cells if s.mode in modes), key=lambda s: s.rate("is_success"), default=None)


def _falls_off(peak: CellStats, big: CellStats) -> bool:
    """A drop from the peak counts as a fall-off only when the two success CIs are apart."""
    return big.rate("is_success") < peak.rate("is_success") and apart(peak, big, "is_success")


# Below this largest scale a curve says nothing of "large w" (the paper's fall-off is at w of 3 and more).
LARGE_SCALE = 3.0


def _fall_off(peak: CellStats, big: CellStats) -> str:
    if big.rate("is_success") >= peak.rate("is_success"):
        if big.scale < LARGE_SCALE:
            return f"w = {big.scale:g} is the largest scale tested: it says nothing of large w"
        return "does not fall off"
    if _falls_off(peak, big):
        return "falls off; the CIs are apart"
    return "below the peak, but the CIs overlap: no clear fall-off"


def _static_verdict(static: CellStats, realtime: CellStats) -> str:
    """Which uncond kind did better; a difference inside the CIs is said to be no clear one."""
    a, b = static.rate("is_success"), realtime.rate("is_success")
    if a == b:
        return "tied"
    side = "static higher" if a > b else "static lower"
    if apart(static, realtime, "is_success"):
        return f"{side}; the CIs are apart"
    return f"{side}, but the CIs overlap: no clear difference"


def _arm(stats: list[CellStats], setting: str, prob: float) -> tuple[CellStats | None, list[CellStats]]:
    """(unguided cell, guided cells) of one training arm on one setting."""
    cells = [s for s in stats if s.setting == setting and s.prob == prob]
    return next((s for s in cells if s.scale == 1.0), None), [s for s in cells if s.scale != 1.0]


def _baseline(stats: list[CellStats], setting: str) -> CellStats | None:
    return next((s for s in stats if s.setting == setting and s.prob == 0 and s.scale == 1.0), None)


def _scale_curves(unguided: CellStats, guided: list[CellStats]) -> list[tuple[str, list[CellStats]]]:
    """(mode, cells by scale from the unguided one) for every mode with at least two guided scales."""
    curves = []
    for mode in sorted({s.mode for s in guided}):
        curve = sorted([unguided] + [s for s in guided if s.mode == mode], key=lambda s: s.scale)
        if len(curve) >= 3:
            curves.append((mode, curve))
    return curves


def _peak(curve: list[CellStats]) -> CellStats:
    return max(curve, key=lambda s: s.rate("is_success"))


def _diff(before: CellStats, after: CellStats, key: str = "is_success") -> float:
    return 100 * (after.rate(key) - before.rate(key))


def _per_seed(before: CellStats, after: CellStats) -> str:
    """Success differences seed by seed, on the training seeds both cells have."""
    seeds = sorted(set(before.seeds) & set(after.seeds))
    return ", ".join(f"{100 * (after.per_seed_success[k] - before.per_seed_success[k]):+.0f}" for k in seeds)


def _change(a: CellStats | None, b: CellStats | None, key: str, scenes: bool = False) -> str:
    """A table cell: b - a in points, (apart) when the CIs are, per seed on success, the scenes that
    changed (``scenes``), and unmatched pools."""
    if a is None or b is None:
        return "—"
    text = f"{_diff(a, b, key):+.1f}" + (" (apart)" if apart(a, b, key) else "")
    if scenes:
        pair = paired(a, b, key)
        text += f"; scenes {pair.gained} up, {pair.lost} down"
    if key == "is_success" and len(set(a.seeds) & set(b.seeds)) > 1:
        text += f"; per seed {_per_seed(a, b)}"
    if a.seeds != b.seeds:
        text += f"; pools seeds {','.join(map(str, a.seeds))} vs {','.join(map(str, b.seeds))}"
    return text


def _count(pairs: list[tuple[CellStats, CellStats]], key: str, lower_is_better: bool = False) -> str:
    pairs = [(a, b) for a, b in pairs if a is not None and b is not None]
    sign = -1 if lower_is_better else 1
    good = sum(apart(a, b, key) and sign * _diff(a, b, key) > 0 for a, b in pairs)
    bad = sum(apart(a, b, key) and sign * _diff(a, b, key) < 0 for a, b in pairs)
    way = "lower" if lower_is_better else "higher"
    return f"{way} with the CIs apart in {good} of {len(pairs)} settings, the other way in {bad}"


def _scene_lines(pairs: list[tuple[CellStats | None, CellStats | None]]) -> list[str]:
    """Guidance scene by scene, pooled over settings: the sign test sees what per-cell CIs cannot.
    Guided and unguided cells of one training run evaluate the same scenes with the same sampling
    noise, so most scenes end alike and only the discordant ones carry the effect."""
    pairs = [(a, b) for a, b in pairs if a is not None and b is not None]
    if not pairs:
        return []
    out = []
    for key, event in (("is_success", "a success"), ("wrong_object", "a wrong-object execution")):
        each = [paired(a, b, key) for a, b in pairs]
        total = sum(each[1:], each[0])
        sure = sum(p.p_value < 0.05 for p in each)
        out.append(
            f"  - Scene by scene, {event} with guidance only in {total.gained} scenes, without only in "
            f"{total.lost}, of {total.pairs} over {len(pairs)} settings: exact sign test p = "
            f"{pval(total.p_value)} (p < 0.05 in {sure} setting(s) alone)."
        )
    return out


def summary(stats: list[CellStats], policy: str) -> list[str]:
    """The paper's claims in brief across every setting, before the tables: a difference counts only
    where the CIs are apart, and each line counts such settings, so no one setting's luck reads as the result."""
    lines = []
    for prob in sorted({s.prob for s in stats if s.prob > 0}):
        arms = {name: _arm(stats, name, prob) for name in settings_of(stats)}
        arms = {name: (u, g) for name, (u, g) in arms.items() if u is not None}
        if not arms:
            continue
        paper = {
            name: next((c for c in g if c.scale == PAPER_BEST_SCALE and c.mode == STATIC_MODES[0]), None)
            for name, (u, g) in arms.items()
        }
        base = {name: _baseline(stats, name) for name in arms}
        guide = f"w = {PAPER_BEST_SCALE:g} {STATIC_MODES[0]} vs unguided"
        lines += [
            (
                f"Points of difference, {policy} p={prob:g}; (apart) marks CIs that are apart; `scenes` counts "
                "the evaluation scenes where the rate's event happens only with guidance (up) or only without "
                "(down): both cells of a training run play the same scenes from the same seeds, so the "
                "sign test on those scenes is exact for these trained models, and the per seed differences show "
                "how much the models differ."
            ),
            "",
            (
                f"| setting | guidance ({guide}): success | guidance: wrong object | training with the swap "
                "(unguided vs baseline): success | swap: wrong object |"
            ),
            "|---|---|---|---|---|",
        ]
        for name, (u, _) in arms.items():
            lines.append(
                f"| `{name}` | {_change(u, paper[name], 'is_success', True)} | "
                f"{_change(u, paper[name], 'wrong_object', True)} | {_change(base[name], u, 'is_success')} | "
                f"{_change(base[name], u, 'wrong_object')} |"
            )
        guided = [(u, paper[n]) for n, (u, _) in arms.items()]
        swapped = [(base[n], u) for n, (u, _) in arms.items()]
        lines += [
            "",
            (
                f"- **Guidance at the paper's setting** ({guide}): success {_count(guided, 'is_success')}; "
                f"wrong object {_count(guided, 'wrong_object', True)} (paper: TAG reduces them)."
            ),
            *_scene_lines(guided),
            (
                f"- **Training with the swap** (the paper trains every model with it, so it makes no claim here): "
                f"success {_count(swapped, 'is_success')}; wrong object {_count(swapped, 'wrong_object', True)}."
            ),
        ]
        sweeps = {name: (u, g) for name, (u, g) in arms.items() if len(g) > 2}
        if sweeps:
            listed = "; ".join(
                f"`{name}` {_peak(g).label}: {_change(u, _peak(g), 'is_success')}" for name, (u, g) in sweeps.items()
            )
            lines.append(
                f"- **Best guided cell of each sweep** against unguided (the best of up to "
                f"{max(len(g) for _, g in sweeps.values())} cells, a pick that flatters guidance): {listed}."
            )
            curves = [(name, mode, c) for name, (u, g) in sweeps.items() for mode, c in _scale_curves(u, g)]
            peaks = "; ".join(f"`{name}` {mode} {_peak(c).scale:g}" for name, mode, c in curves)
            falls = sum(_falls_off(_peak(c), c[-1]) for _, _, c in curves)
            lines.append(
                f"- **Guidance-scale curve** (paper: peaks near {PAPER_BEST_SCALE:g} and falls off at large "
                f"scales): peaks at w = {peaks}; at the largest scale success is below the peak with the CIs "
                f"apart in {falls} of {len(curves)} curves."
            )
            duels = []
            for _, g in sweeps.values():
                static = _best(g, STATIC_MODES)
                realtime = _best(g, REALTIME_MODES)
                if static is not None and realtime is not None:
                    duels.append((static, realtime))
            if duels:
                d = [100 * (s.rate("is_success") - r.rate("is_success")) for s, r in duels]
                lines.append(
                    f"- **Static against real-time uncond images** (paper: static better), the best cell of "
                    f"each: static higher in {sum(x > 0 for x in d)}, tied in {sum(x == 0 for x in d)}, lower "
                    f"in {sum(x < 0 for x in d)} of {len(duels)} sweeps; the CIs apart in "
                    f"{sum(apart(s, r, 'is_success') for s, r in duels)}."
                )
        lines.append("")
    if not lines:
        return []
    return [
        "## Summary",
        "",
        *lines,
        (
            "Per setting in full under [Against the paper's claims](#against-the-papers-claims). Per seed "
            "differences pair the two cells' common training seeds."
        ),
        "",
    ]


def comparison(stats: list[CellStats], policy: str) -> list[str]:
    """The paper's three claims, checked against these numbers (wording follows the numbers)."""
    lines = []
    tag_probs = sorted({s.prob for s in stats if s.prob > 0})
    for setting in settings_of(stats):
        for prob in tag_probs:
            unguided, guided = _arm(stats, setting, prob)
            if unguided is None or not guided:
                continue
            lines.append(
                f"**`{setting}`, {policy} p={prob:g}** (unguided success {100 * unguided.rate('is_success'):.1f}%):"
            )
            for mode, curve in _scale_curves(unguided, guided):
                peak, big = _peak(curve), curve[-1]
                lo, hi = peak.interval("is_success")
                vs_unguided = (
                    "" if peak is unguided else (f"; against unguided, {overlap(unguided, peak, 'is_success')}")
                )
                lines.append(
                    f"- {mode}: success peaks at w = {peak.scale:g} ({100 * peak.rate('is_success'):.1f}%, CI "
                    f"{100 * lo:.0f}-{100 * hi:.0f}; paper: about {PAPER_BEST_SCALE}){vs_unguided}; "
                    f"at w = {big.scale:g} it is {100 * big.rate('is_success'):.1f}% ({_fall_off(peak, big)})."
                )
            static = _best(guided, STATIC_MODES)
            realtime = _best(guided, REALTIME_MODES)
            if static and realtime:
                lines.append(
                    f"- Static against real-time uncond images: best static {static.label} "
                    f"{100 * static.rate('is_success'):.1f}% vs best real-time {realtime.label} "
                    f"{100 * realtime.rate('is_success'):.1f}% ({_static_verdict(static, realtime)}; "
                    "paper: static better)."
                )
            base = _baseline(stats, setting)
            best = max(guided, key=lambda s: s.rate("is_success"))
            # The two parts of TAG apart: the swap in training (vs the baseline), then guidance.
            if base is not None:
                lines.append(
                    f"- Training with the swap, unguided (the paper trains every model with it, so it makes no "
                    f"claim here): success baseline {pct(base, 'is_success')}, {policy} "
                    f"{pct(unguided, 'is_success')}: {points(base, unguided, 'is_success')}"
                    f"{_unmatched(base, unguided, policy)}."
                )
            wrong = [] if base is None else [f"baseline {pct(base, 'wrong_object')}"]
            swap = (
                ""
                if base is None
                else (
                    f" (training with the swap: {points(base, unguided, 'wrong_object')}"
                    f"{_unmatched(base, unguided, policy)})"
                )
            )
            wrong += [
                f"{policy} unguided {pct(unguided, 'wrong_object')}{swap}",
                (
                    f"at its most successful guided cell ({best.label}) {pct(best, 'wrong_object')} "
                    f"(guidance: {points(unguided, best, 'wrong_object')})"
                ),
            ]
            lines.append(f"- Wrong-object executions: {'; '.join(wrong)}. Paper: TAG reduces them.")
            lines.append("")
    empty = (
        "Not enough cells yet to compare: each claim needs an unguided TAG cell and a guided one "
        "(two guided scales of a mode for the guidance-scale curve)."
    )
    return lines or [empty, ""]
