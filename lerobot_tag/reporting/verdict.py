"""The primary claims of a results page and the one rule that gives each its verdict.

The claims are written in the experiment's config (``primary_claims``) before the verdicts are computed;
every other test on the page is exploratory (:mod:`.pvalues`). The rule, fixed here:

- the family of primary claims on a page is corrected with Holm at ``ALPHA``;
- a directional claim (``up`` / ``down``) **holds** when its Holm-adjusted p is below ``ALPHA`` and the effect
  has the claimed sign, is **contradicted** when it is below with the other sign, else is **not shown**;
- ``same`` (e.g. across bases) is **contradicted** when the adjusted p of the difference is below ``ALPHA``,
  **holds** when the difference's interval lies within +-``margin``, else is **not shown**: a difference that
  is not significant does not show sameness;
- ``not_below`` (e.g. an inpainter against exact counterfactuals) **holds** when the interval's low end is
  above -``margin``, is **contradicted** when the adjusted p is below ``ALPHA`` with a negative effect, else is
  **not shown**;
- a claim over training seeds needs at least ``MIN_SEEDS`` seeds; a claim whose cells are missing is **not
  tested**, saying what is missing.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .stats import BOOTSTRAP_SAMPLES, Estimate, holm

ALPHA = 0.05
MIN_SEEDS = 3
DIRECTIONS = ("up", "down", "same", "not_below")
UNITS = {"scenes": "scenes of these checkpoints", "seeds": "training seeds"}


def describe_unit(e: Estimate) -> str:
    """``2700 scenes of these checkpoints``, ``3 training seeds``, ``1 training seed``."""
    return f"{e.n} {UNITS[e.unit]}" if e.n != 1 else f"1 {UNITS[e.unit].replace('seeds', 'seed')}"


@dataclass(frozen=True)
class ClaimSpec:
    """One primary claim as the config writes it: what is compared (``kind`` and its parameters), the metric,
    the claimed direction, and the margin of ``same`` / ``not_below`` claims (in percentage points)."""

    name: str
    text: str
    kind: str
    direction: str = "up"
    metric: str = "is_success"
    margin: float = 5.0
    params: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        if self.direction not in DIRECTIONS:
            raise ValueError(f"primary claim {self.name!r}: direction {self.direction!r} is not one of {DIRECTIONS}")


@dataclass(frozen=True)
class Verdict:
    spec: ClaimSpec
    estimate: Estimate | None
    adjusted_p: float | None
    verdict: str  # holds | not shown | contradicted | not tested
    reason: str = ""


def _too_few_seeds(est: Estimate) -> bool:
    return est.unit == "seeds" and est.n < MIN_SEEDS


def _rule(spec: ClaimSpec, est: Estimate, adjusted: float) -> tuple[str, str]:
    m = spec.margin / 100
    significant = adjusted < ALPHA
    if spec.direction in ("up", "down"):
        sign = 1 if spec.direction == "up" else -1
        if significant:
            return ("holds", "") if sign * est.effect > 0 else ("contradicted", "significant the other way")
        return "not shown", ""
    if spec.direction == "same":
        if significant:
            return "contradicted", "the difference is significant"
        if -m <= est.low and est.high <= m:
            return "holds", f"the interval lies within +-{spec.margin:g} points"
        return "not shown", f"the interval reaches beyond +-{spec.margin:g} points"
    if significant and est.effect < 0:
        return "contradicted", "significantly below"
    if est.low > -m:
        return "holds", f"the interval's low end is above -{spec.margin:g} points"
    return "not shown", f"the interval reaches below -{spec.margin:g} points"


def verdicts(claims: list[tuple[ClaimSpec, Estimate | None, str]]) -> list[Verdict]:
    """Each claim's verdict; ``claims`` holds (spec, estimate or None, why it is missing), Holm over the tested."""
    # The family: the claims that can be decided (a claim over too few seeds is reported, not tested).
    tested = [(i, est) for i, (_, est, _) in enumerate(claims) if est is not None and not _too_few_seeds(est)]
    adjusted = dict(zip([i for i, _ in tested], holm([est.p for _, est in tested]), strict=True))
    out = []
    for i, (spec, est, missing) in enumerate(claims):
        if est is None:
            out.append(Verdict(spec, None, None, "not tested", missing))
        elif _too_few_seeds(est):
            reason = f"{_count(est.n, 'training seed')}; the rule asks for at least {MIN_SEEDS}"
            out.append(Verdict(spec, est, None, "not shown", reason))
        else:
            out.append(Verdict(spec, est, adjusted[i], *_rule(spec, est, adjusted[i])))
    return out


def _points(x: float) -> str:
    return f"{100 * x:+.1f}"


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"


def fmt_p(p: float | None, unit: str) -> str:
    """A claim's p; a bootstrap p of 0 is below the resolution of its samples, not zero."""
    if p is None:
        return "-"
    floor = 1 / BOOTSTRAP_SAMPLES if unit == "seeds" else None
    return f"< {floor:g}" if floor is not None and p < floor else f"{p:.2g}"


def table(results: list[Verdict]) -> list[str]:
    """The "What holds" table and its rule, as markdown lines."""
    lines = [
        "| primary claim | effect, points [95% interval] | unit of evidence | p (Holm) | verdict |",
        "|---|---|---|---|---|",
    ]
    for v in results:
        if v.estimate is None:
            lines.append(f"| {v.spec.text} | - | - | - | **not tested**: {v.reason} |")
            continue
        e = v.estimate
        unit = describe_unit(e)
        detail = f"; {e.detail}" if e.detail else ""
        reason = f" ({v.reason})" if v.reason else ""
        lines.append(
            f"| {v.spec.text} | {_points(e.effect)} [{_points(e.low)}, {_points(e.high)}]{detail} | {unit} | "
            f"{fmt_p(e.p, e.unit)} ({fmt_p(v.adjusted_p, e.unit)}) | **{v.verdict}**{reason} |"
        )
    return lines


RULE_TEXT = (
    f"The primary claims are written in the config before the verdicts are computed, and corrected together "
    f"(Holm, alpha {ALPHA}). A directional claim holds when its adjusted p is below {ALPHA} with the claimed sign "
    "and is contradicted with the other sign; a sameness claim is contradicted by a significant difference and "
    "holds only when the difference's interval lies within its margin; a claim over training seeds needs at least "
    f"{MIN_SEEDS}. Scenes of these checkpoints: an exact sign test on the scenes whose outcome differs, with a "
    "bootstrap interval over scenes; it says what these trained models do. Training seeds: a hierarchical "
    "bootstrap (seeds, then scenes within a seed); it says what the recipe does, and with few seeds it is wide. "
    "Every other p-value on this page is exploratory, with its Benjamini-Hochberg q-value over the page beside it."
)
