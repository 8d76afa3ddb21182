"""Intervals and tests for the attention report: percentile bootstrap (fixed seed, so a report
regenerates identically), Wilcoxon for paired scene-level differences, Mann-Whitney for success vs
failure, with the AUC (the probability that a successful episode's share exceeds a failed one's)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

RESAMPLES = 10_000
LEVEL = 0.95


def _rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


def bootstrap_mean(x, seed: int = 0) -> tuple[float, float, float]:
    """(mean, low, high): the mean and its 95% percentile-bootstrap interval."""
    x = np.asarray(x, dtype=float)
    idx = _rng(seed).integers(0, len(x), size=(RESAMPLES, len(x)))
    means = x[idx].mean(axis=1)
    a = (1 - LEVEL) / 2
    return float(x.mean()), float(np.quantile(means, a)), float(np.quantile(means, 1 - a))


@dataclass(frozen=True)
class Paired:
    mean: float
    low: float
    high: float
    p: float  # Wilcoxon signed-rank, two-sided
    n: int


def paired_difference(a, b, seed: int = 0) -> Paired:
    """``a - b`` over the same scenes: mean difference with its bootstrap interval, and Wilcoxon's p."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    mean, low, high = bootstrap_mean(d, seed)
    p = float(stats.wilcoxon(d).pvalue) if np.any(d != 0) else 1.0
    return Paired(mean, low, high, p, len(d))


@dataclass(frozen=True)
class Groups:
    n_yes: int
    n_no: int
    mean_yes: float
    mean_no: float
    diff: float  # mean_yes - mean_no
    diff_low: float
    diff_high: float
    auc: float  # P(yes > no) + P(tie) / 2
    auc_low: float
    auc_high: float
    p: float  # Mann-Whitney U, two-sided


def auc(yes: np.ndarray, no: np.ndarray) -> float:
    return float(stats.mannwhitneyu(yes, no).statistic / (len(yes) * len(no)))


def compare_groups(yes, no, seed: int = 0) -> Groups | None:
    """A value in the ``yes`` episodes (e.g. successful) against the ``no`` ones: the difference of
    means and the AUC, each with a bootstrap interval (groups resampled separately), and Mann-Whitney's p.
    None when a group is empty."""
    yes, no = np.asarray(yes, dtype=float), np.asarray(no, dtype=float)
    if len(yes) == 0 or len(no) == 0:
        return None
    rng = _rng(seed)
    iy = rng.integers(0, len(yes), size=(RESAMPLES, len(yes)))
    ino = rng.integers(0, len(no), size=(RESAMPLES, len(no)))
    diffs = yes[iy].mean(axis=1) - no[ino].mean(axis=1)
    # AUC of each resample from ranks: (rank sum of yes - n_yes (n_yes + 1) / 2) / (n_yes n_no).
    both = np.concatenate([yes[iy], no[ino]], axis=1)
    ranks = stats.rankdata(both, axis=1)
    aucs = (ranks[:, : len(yes)].sum(axis=1) - len(yes) * (len(yes) + 1) / 2) / (len(yes) * len(no))
    a = (1 - LEVEL) / 2
    q = lambda v: (float(np.quantile(v, a)), float(np.quantile(v, 1 - a)))  # noqa: E731
    return Groups(
        len(yes),
        len(no),
        float(yes.mean()),
        float(no.mean()),
        float(yes.mean() - no.mean()),
        *q(diffs),
        auc(yes, no),
        *q(aucs),
        float(stats.mannwhitneyu(yes, no).pvalue),
    )
