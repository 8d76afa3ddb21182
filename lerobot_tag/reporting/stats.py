"""The statistics of every results page: intervals, exact tests, the hierarchical bootstrap, corrections.

Two units of evidence, never mixed up:
- **scenes of these checkpoints**: two cells of one trained model play the same scenes (episode seed and
  instruction), so the exact sign test on the scenes whose outcome differs is exact *for these models*;
- **training seeds**: a claim about a recipe or a base (the swap, an inpainter, pi0 vs pi05) is about the
  seeds it could have been trained with. The hierarchical bootstrap resamples seeds, then scenes within
  each seed, and its interval is stated with the number of seeds (with 3 seeds it has 10 distinct seed
  draws: it is coarse, and it is wide where the seeds disagree, as it should be).

The arithmetic is scipy's (binomial, Welch, Alexander-Govern) and statsmodels' (Holm, Benjamini-Hochberg).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import alexandergovern, binomtest, ttest_ind

BOOTSTRAP_SAMPLES = 10_000


def wilson(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial rate (sound at 0% and 100%, unlike the normal one)."""
    if n <= 0:
        raise ValueError("wilson() needs at least one trial")
    ci = binomtest(successes, n).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def sign_test(up: int, down: int) -> float:
    """Two-sided exact sign test on the discordant pairs (1 when there are none)."""
    n = up + down
    return 1.0 if n == 0 else float(binomtest(up, n, 0.5, alternative="two-sided").pvalue)


def changes(gained: int, lost: int, scenes: int) -> np.ndarray:
    """The per-scene changes (1 gained, -1 lost, 0 unchanged) of a paired comparison from its counts."""
    return np.array([1.0] * gained + [-1.0] * lost + [0.0] * (scenes - gained - lost))


def effects_difference(groups: list[np.ndarray]) -> float:
    """Whether the mean per-scene change differs between groups (e.g. two bases' guidance effects on their own
    scenes): Welch's t-test for two groups, the Alexander-Govern test (unequal variances) for more. A test of the
    difference of the effects, never a difference of two verdicts; 1 when it cannot be computed."""
    groups = [np.asarray(g, dtype=float) for g in groups if len(g) > 1]
    if len(groups) < 2 or all(np.var(g) == 0 for g in groups):
        return 1.0 if len({float(np.mean(g)) for g in groups}) <= 1 else 0.0
    if len(groups) == 2:
        p = ttest_ind(groups[0], groups[1], equal_var=False).pvalue
    else:
        p = alexandergovern(*groups).pvalue
    return 1.0 if not np.isfinite(p) else float(p)


@dataclass(frozen=True)
class Estimate:
    """A difference with its 95% interval and a two-sided p-value, and the unit it was computed over."""

    effect: float  # in the data's units (a difference of rates: a fraction)
    low: float
    high: float
    p: float
    unit: str  # "scenes" or "seeds"
    n: int  # scenes, or training seeds
    detail: str = ""  # e.g. "+54 / -21 scenes" or "per seed +39, -7, +19"


def _two_sided(samples: np.ndarray) -> float:
    """The bootstrap p of a zero effect: twice the smaller tail at 0 (at most 1)."""
    return float(min(1.0, 2 * min((samples <= 0).mean(), (samples >= 0).mean())))


def _interval(samples: np.ndarray) -> tuple[float, float]:
    lo, hi = np.percentile(samples, [2.5, 97.5])
    return float(lo), float(hi)


def scene_estimate(diffs: np.ndarray, seed: int = 0) -> Estimate:
    """Paired per-scene differences (after - before, each -1, 0 or 1) of given checkpoints: the mean with a
    bootstrap interval over scenes, and the exact sign test."""
    diffs = np.asarray(diffs, dtype=float)
    up, down = int((diffs > 0).sum()), int((diffs < 0).sum())
    rng = np.random.default_rng(seed)
    boot = diffs[rng.integers(0, len(diffs), size=(BOOTSTRAP_SAMPLES, len(diffs)))].mean(axis=1)
    low, high = _interval(boot)
    return Estimate(float(diffs.mean()), low, high, sign_test(up, down), "scenes", len(diffs), f"+{up} / -{down}")


def hierarchical_samples(per_seed: dict[int, np.ndarray], seed: int = 0) -> np.ndarray:
    """Bootstrap means of per-scene differences: resample training seeds, then scenes within each drawn seed.

    A scene resample of a seed is drawn as multinomial counts of its distinct values (exact, and cheap for
    the -1 / 0 / 1 differences of binary outcomes)."""
    seeds = sorted(per_seed)
    k, rng = len(seeds), np.random.default_rng(seed)
    draws = rng.integers(0, k, size=(BOOTSTRAP_SAMPLES, k))
    means = np.empty((k, BOOTSTRAP_SAMPLES, k))  # seed, bootstrap sample, draw position
    for i, s in enumerate(seeds):
        values, counts = np.unique(np.asarray(per_seed[s], dtype=float), return_counts=True)
        n = int(counts.sum())
        means[i] = rng.multinomial(n, counts / n, size=(BOOTSTRAP_SAMPLES, k)) @ values / n
    picked = means[draws, np.arange(BOOTSTRAP_SAMPLES)[:, None], np.arange(k)[None, :]]
    return picked.mean(axis=1)


def seed_estimate(per_seed: dict[int, np.ndarray], seed: int = 0) -> Estimate:
    """A recipe's or a base's effect over training seeds: the mean of the seeds' mean differences, with the
    hierarchical bootstrap's interval and p."""
    samples = hierarchical_samples(per_seed, seed)
    effect = float(np.mean([np.mean(per_seed[s]) for s in sorted(per_seed)]))
    low, high = _interval(samples)
    detail = "per seed " + ", ".join(f"{100 * np.mean(per_seed[s]):+.0f}" for s in sorted(per_seed))
    return Estimate(effect, low, high, _two_sided(samples), "seeds", len(per_seed), detail)


def seed_difference(a: dict[int, np.ndarray], b: dict[int, np.ndarray], seed: int = 0) -> Estimate:
    """The difference of two groups' seed-unit effects (a - b; e.g. two bases, trained on their own seeds):
    independent hierarchical bootstraps, differenced."""
    sa, sb = hierarchical_samples(a, seed), hierarchical_samples(b, seed + 1)
    effect = float(np.mean([np.mean(v) for v in a.values()]) - np.mean([np.mean(v) for v in b.values()]))
    low, high = _interval(sa - sb)
    return Estimate(effect, low, high, _two_sided(sa - sb), "seeds", min(len(a), len(b)))


def holm(pvalues: list[float]) -> list[float]:
    """Holm-adjusted p-values of a family (the primary claims)."""
    from statsmodels.stats.multitest import multipletests

    return [] if not pvalues else [float(p) for p in multipletests(pvalues, method="holm")[1]]


def benjamini_hochberg(pvalues: list[float]) -> list[float]:
    """Benjamini-Hochberg q-values of a family (a page's exploratory tests)."""
    from statsmodels.stats.multitest import multipletests

    return [] if not pvalues else [float(q) for q in multipletests(pvalues, method="fdr_bh")[1]]
