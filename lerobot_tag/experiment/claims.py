"""The paper's claims checked against the pooled cells: per setting in full, and in brief across settings.

The wording is computed from the numbers (a difference is called one only when the 95% intervals
are apart), so the page says what the evaluations show, whichever way that goes.
"""

from __future__ import annotations

from .cells import CellStats, apart, overlap, pct, points, settings_of

STATIC_MODES = ("background", "black")
REALTIME_MODES = ("erase", "gray_mask", "black_mask")
PAPER_BEST_SCALE = 1.25


def _unmatched(base: CellStats, tag: CellStats) -> str:
    """A note when two arms' cells pool different training seeds (seeds differ more than arms may)."""
    if base.seeds == tag.seeds:
        return ""
    return f"; unmatched training seeds: baseline {list(base.seeds)}, tag_pi0 {list(tag.seeds)}"


def _best(stats: list[CellStats], setting: str, prob: float, modes) -> CellStats | None:
    cand = [s for s in stats if s.setting == setting and s.prob == prob and s.mode in modes]
    return max(cand, key=lambda s: s.rate("is_success"), default=None)


def _fall_off(peak: CellStats, big: CellStats) -> str:
    """A drop from the peak counts as a fall-off only when the two success CIs are apart."""
    if big.rate("is_success") >= peak.rate("is_success"):
        return "does not fall off"
    if apart(peak, big, "is_success"):
        return "falls off; the CIs are apart"
    return "below the peak, but the CIs overlap: no clear fall-off"


def comparison(stats: list[CellStats]) -> list[str]:
    """The paper's three claims, checked against these numbers (wording follows the numbers)."""
    lines = []
    tag_probs = sorted({s.prob for s in stats if s.prob > 0})
    for setting in settings_of(stats):
        for prob in tag_probs:
            cells = [s for s in stats if s.setting == setting and s.prob == prob]
            unguided = next((s for s in cells if s.scale == 1.0), None)
            guided = [s for s in cells if s.scale != 1.0]
            if unguided is None or not guided:
                continue
            lines.append(f"**`{setting}`, tag_pi0 p={prob:g}** (unguided success "
                         f"{100 * unguided.rate('is_success'):.1f}%):")
            for mode in sorted({s.mode for s in guided}):
                curve = sorted([unguided] + [s for s in guided if s.mode == mode], key=lambda s: s.scale)
                if len(curve) < 3:
                    continue
                peak = max(curve, key=lambda s: s.rate("is_success"))
                big = curve[-1]
                lo, hi = peak.interval("is_success")
                vs_unguided = "" if peak is unguided else (
                    f"; against unguided, {overlap(unguided, peak, 'is_success')}")
                lines.append(
                    f"- {mode}: success peaks at w = {peak.scale:g} ({100 * peak.rate('is_success'):.1f}%, CI "
                    f"{100 * lo:.0f}-{100 * hi:.0f}; paper: about {PAPER_BEST_SCALE}){vs_unguided}; "
                    f"at w = {big.scale:g} it is {100 * big.rate('is_success'):.1f}% ({_fall_off(peak, big)})."
                )
            static = _best(stats, setting, prob, STATIC_MODES)
            realtime = _best(stats, setting, prob, REALTIME_MODES)
            if static and realtime:
                verdict = "beat" if static.rate("is_success") > realtime.rate("is_success") else "do not beat"
                lines.append(
                    f"- Static uncond images {verdict} real-time ones: best static {static.label} "
                    f"{100 * static.rate('is_success'):.1f}% vs best real-time {realtime.label} "
                    f"{100 * realtime.rate('is_success'):.1f}% ({overlap(static, realtime, 'is_success')}; "
                    "paper: static better)."
                )
            base = next((s for s in stats if s.setting == setting and s.prob == 0 and s.scale == 1.0), None)
            best = max(guided, key=lambda s: s.rate("is_success"))
            # The two parts of TAG apart: the swap in training (vs the baseline), then guidance.
            if base is not None:
                lines.append(
                    f"- Training with the swap, unguided (the paper trains every model with it, so it makes no "
                    f"claim here): success baseline {pct(base, 'is_success')}, tag_pi0 "
                    f"{pct(unguided, 'is_success')}: {points(base, unguided, 'is_success')}"
                    f"{_unmatched(base, unguided)}."
                )
            wrong = [] if base is None else [f"baseline {pct(base, 'wrong_object')}"]
            swap = "" if base is None else (f" (training with the swap: {points(base, unguided, 'wrong_object')}"
                                            f"{_unmatched(base, unguided)})")
            wrong += [f"tag_pi0 unguided {pct(unguided, 'wrong_object')}{swap}",
                      (f"at its most successful guided cell ({best.label}) {pct(best, 'wrong_object')} "
                       f"(guidance: {points(unguided, best, 'wrong_object')})")]
            lines.append(f"- Wrong-object executions: {'; '.join(wrong)}. Paper: TAG reduces them.")
            lines.append("")
    empty = ("Not enough cells yet to compare: each claim needs an unguided tag_pi0 cell and a guided one "
             "(two guided scales of a mode for the guidance-scale curve).")
    return lines or [empty, ""]
