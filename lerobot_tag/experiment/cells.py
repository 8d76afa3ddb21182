"""Evaluation cells pooled over training seeds, and the interval arithmetic every comparison uses.

One JSON per (run, setting, guidance cell) holds its episodes; a ``CellStats`` pools the episodes of
every training seed of a cell. Rates carry 95% Wilson intervals (sound at 0% and 100%); the process
score a normal-approximation one. Two rates differ, on this page's terms, only when their intervals
are apart. The binomial arithmetic is scipy's (``binomtest``), not written out here.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

from scipy.stats import binomtest

from ..reporting.provenance import check_one_checkpoint
from ..reporting.pvalues import pval
from ..reporting.stats import wilson

RATES = ("is_success", "wrong_object", "near_miss")
Z95 = 1.959964


@dataclass
class CellStats:
    """One cell pooled over training seeds."""

    setting: str
    prob: float
    scale: float
    mode: str | None
    n: int
    seeds: tuple[int, ...]
    counts: dict[str, int]
    per_seed_success: dict[int, float]
    process_mean: float
    process_half: float
    # (training seed, episode seed, instruction) -> that episode's outcomes: every cell of a training
    # seed runs the same scenes with the same sampling noise, so two cells can be compared scene by scene.
    outcomes: dict[tuple, dict[str, bool]] = field(default_factory=dict)
    guided_steps: str = "all"  # which denoising steps were guided (a plan.INTERVALS name)

    def rate(self, key: str) -> float:
        return self.counts[key] / self.n

    def interval(self, key: str) -> tuple[float, float]:
        return wilson(self.counts[key], self.n)

    def fmt(self, key: str) -> str:
        lo, hi = self.interval(key)
        return f"{100 * self.rate(key):.1f} [{100 * lo:.0f}, {100 * hi:.0f}]"

    @property
    def label(self) -> str:
        if self.scale == 1.0:
            return "w = 1 (no guidance)"
        return f"w = {self.scale:g}, {self.mode}"


def load_cells(results_dir: Path) -> list[dict]:
    files = sorted(results_dir.glob("*/*/*.json"))
    if not files:
        raise FileNotFoundError(
            f"No evaluation results under {results_dir}; run lerobot-tag-experiment --stages='[eval]' first."
        )
    cells = [json.loads(f.read_text()) for f in files]
    for key, default in (("policy_type", "tag_pi0"), ("counterfactual_source", "render")):
        kinds = sorted({c.get(key, default) for c in cells})  # cells written before the field: the default
        if len(kinds) > 1:
            raise ValueError(
                f"{results_dir} holds cells of several {key}s ({kinds}); one page pools one {key}: give each its "
                "own results_dir (the pages that compare them read several results folders)."
            )
    return cells


def _cell_key(c: dict) -> tuple:
    """(setting, training prob, scale, mode, guided steps) of a result file; w = 1 has no mode."""
    mode = c["uncond_mode"] if c["guidance_scale"] != 1.0 else None
    return c["setting"]["name"], c["counterfactual_prob"], c["guidance_scale"], mode, c.get("interval", "all")


def split_schedule_sweep(cells: list[dict]) -> tuple[list[dict], list[dict]]:
    """(the main plan's cells, the guidance-schedule sweep's own cells); the guider sweep's are in neither
    (:func:`guider_sweep`)."""
    cells = [c for c in cells if not c.get("guider_sweep")]
    return [c for c in cells if not c.get("schedule_sweep")], [c for c in cells if c.get("schedule_sweep")]


def guider_sweep(cells: list[dict]) -> list[dict]:
    """The guider sweep's own cells (a guidance variant each, pooled apart from the main tables)."""
    return [c for c in cells if c.get("guider_sweep")]


def matched_seeds(cells: list[dict]) -> tuple[list[dict], list[dict]]:
    """Keep, per (setting, training prob), only the training seeds evaluated on every cell of that
    group, so that no comparison sets one seed set against another (seeds differ far more than
    guidance scales do). Returns (kept, left out)."""
    seeds: dict[tuple, dict[tuple, set[int]]] = defaultdict(lambda: defaultdict(set))
    for c in cells:
        key = _cell_key(c)
        seeds[key[:2]][key[2:]].add(c["train_seed"])
    common = {g: set.intersection(*by_cell.values()) for g, by_cell in seeds.items()}
    kept: list[dict] = []
    left_out: list[dict] = []
    for c in cells:
        (kept if c["train_seed"] in common[_cell_key(c)[:2]] else left_out).append(c)
    return kept, left_out


def pool(cells: list[dict]) -> list[CellStats]:
    """Cells pooled over training seeds; refuses a run whose cells of one setting come from different checkpoints."""
    check_one_checkpoint(cells)
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for c in cells:
        groups[_cell_key(c)].append(c)
    out = []
    for (setting, prob, scale, mode, interval), group in sorted(groups.items(), key=lambda kv: _sort_key(kv[0])):
        episodes = [e for c in group for e in c["episodes"]]
        scores = [float(e["process_score"]) for e in episodes]
        n = len(episodes)
        mean = sum(scores) / n
        var = sum((s - mean) ** 2 for s in scores) / max(n - 1, 1)
        out.append(
            CellStats(
                setting=setting,
                prob=prob,
                scale=scale,
                mode=mode,
                n=n,
                seeds=tuple(sorted(c["train_seed"] for c in group)),
                counts={k: sum(bool(e[k]) for e in episodes) for k in RATES},
                per_seed_success={
                    c["train_seed"]: sum(e["is_success"] for e in c["episodes"]) / len(c["episodes"]) for c in group
                },
                process_mean=mean,
                process_half=Z95 * math.sqrt(var / n),
                outcomes={
                    (c["train_seed"], e["episode_seed"], e["instruction"]): {k: bool(e[k]) for k in RATES}
                    for c in group
                    for e in c["episodes"]
                },
                guided_steps=interval,
            )
        )
    return out


def _setting_order(setting: str) -> tuple:
    return setting != "nominal", setting  # nominal first, then by name


def settings_of(stats: list[CellStats]) -> list[str]:
    return sorted({s.setting for s in stats}, key=_setting_order)


def grid_settings_of(stats: list[CellStats]) -> list[str]:
    """Settings with a guidance sweep: more than two guided cells."""
    return [n for n in settings_of(stats) if sum(s.setting == n and s.scale != 1.0 for s in stats) > 2]


def _sort_key(key: tuple) -> tuple:
    setting, prob, scale, mode, interval = key
    return (*_setting_order(setting), -prob, scale, mode or "", interval != "all", interval)


def pct(s: CellStats, key: str) -> str:
    lo, hi = s.interval(key)
    return f"{100 * s.rate(key):.1f}% [{100 * lo:.0f}, {100 * hi:.0f}]"


def apart(a: CellStats, b: CellStats, key: str) -> bool:
    (alo, ahi), (blo, bhi) = a.interval(key), b.interval(key)
    return not (alo <= bhi and blo <= ahi)


def overlap(a: CellStats, b: CellStats, key: str) -> str:
    return "the CIs are apart" if apart(a, b, key) else "the CIs overlap"


def points(before: CellStats, after: CellStats, key: str) -> str:
    d = 100 * (after.rate(key) - before.rate(key))
    return f"{'-' if d < 0 else '+'}{abs(d):.1f} points ({overlap(before, after, key)})"


@dataclass(frozen=True)
class Paired:
    """Two cells scene by scene: episodes where ``key`` is true only after (gained) or only before (lost)."""

    gained: int
    lost: int
    pairs: int

    @property
    def p_value(self) -> float:
        """Exact two-sided sign (McNemar) test on the discordant scenes: under no effect each discordant
        scene is equally likely to go either way."""
        n = self.gained + self.lost
        if n == 0:
            return 1.0
        return float(binomtest(self.gained, n, 0.5, alternative="two-sided").pvalue)

    def __add__(self, other: Paired) -> Paired:
        return Paired(self.gained + other.gained, self.lost + other.lost, self.pairs + other.pairs)


def paired(before: CellStats, after: CellStats, key: str, seeds: set[int] | None = None) -> Paired:
    """Compare two cells on the scenes both ran (same training seed, episode seed and instruction), only those
    of the training ``seeds`` when given."""
    common = {k for k in before.outcomes.keys() & after.outcomes.keys() if seeds is None or k[0] in seeds}
    gained = sum(after.outcomes[k][key] and not before.outcomes[k][key] for k in common)
    lost = sum(before.outcomes[k][key] and not after.outcomes[k][key] for k in common)
    return Paired(gained, lost, len(common))


def versus(before: CellStats | None, after: CellStats | None, key: str = "is_success") -> str:
    """``+gained / -lost (p ...)`` of ``after`` against ``before`` on their common scenes (exact sign test);
    ``-`` when either is missing or they share no scene."""
    if before is None or after is None:
        return "-"
    d = paired(before, after, key)
    p = d.p_value
    return f"+{d.gained} / -{d.lost} (p {pval(p, floor=1e-4)})" if d.pairs else "-"
