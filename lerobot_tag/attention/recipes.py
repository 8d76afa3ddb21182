"""Does training with the swap raise the target share? The attention report's comparison of the two training
recipes (``counterfactual_prob`` > 0 against the baseline's 0), seed by seed on the same scenes, and each run's
own numbers, with whether its share predicts its episodes' success.

A run folder is placed by its experiment run's name (``prob0.1_seed2``, ``tag_pi05_prob0_seed1``; a suffix such
as ``_retrain`` is allowed) and the policy type in its ``run.json``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ..reporting.layout import DEFAULT_POLICY_TYPE, TrainRun
from .runs import Run, excesses, fmt_ci, fmt_p, scene_values
from .stats import Groups, Paired, bootstrap_mean, compare_groups, paired_difference

_RUN_NAME = re.compile(r"^(?:tag_[a-z0-9]+_)?prob(?P<prob>\d+(?:\.\d+)?)_seed(?P<seed>\d+)")


def training_run(run: Run) -> TrainRun | None:
    """The training run an attention folder measured, or None when its name does not say."""
    m = _RUN_NAME.match(run.name)
    if m is None:
        return None
    return TrainRun(float(m["prob"]), int(m["seed"]), run.config.get("policy_type", DEFAULT_POLICY_TYPE))


def recipe_pairs(runs: list[Run]) -> list[tuple[int, Run, Run]]:
    """(training seed, swap run, baseline run) for each policy type and seed that has both recipes."""
    by: dict[tuple[str, int, bool], Run] = {}
    for run in runs:
        t = training_run(run)
        if t is None:
            continue
        key = (t.policy_type, t.seed, t.counterfactual_prob > 0)
        if key in by:
            raise ValueError(
                f"{by[key].path} and {run.path} both measure {t.name} ({t.policy_type}); a run has one "
                "checkpoint: remove the folder of the checkpoint that is no longer the run's."
            )
        by[key] = run
    return [
        (seed, by[(ptype, seed, True)], base)
        for (ptype, seed, swap), base in sorted(by.items())
        if not swap and (ptype, seed, True) in by
    ]


def _paired_scenes(a: Run, b: Run, setting: str) -> tuple[list[dict], list[dict]]:
    """The scenes both runs measured in ``setting``, in the same order."""
    theirs = {s["reset_seed"]: s for s in b.scenes.get(setting, [])}
    mine = [s for s in a.scenes.get(setting, []) if s["reset_seed"] in theirs]
    return mine, [theirs[s["reset_seed"]] for s in mine]


def _specific(scenes: list[dict]) -> np.ndarray:
    """Per scene: the target's excess attention over chance minus a distractor's (is it the target, or any block?)."""
    t_ex, d_ex = excesses(scenes, "plain")
    return t_ex - d_ex


@dataclass(frozen=True)
class SeedDifference:
    """One training seed's swap run against its baseline on one setting's shared scenes."""

    seed: int
    swap: Run
    base: Run
    swap_shares: np.ndarray  # plain target share per scene
    base_shares: np.ndarray
    share: Paired  # swap - baseline, paired by scene
    specific: np.ndarray  # per scene: swap's target-over-distractor excess - baseline's
    on_target: Paired


def seed_differences(pairs: list[tuple[int, Run, Run]]) -> dict[str, list[SeedDifference]]:
    """Per setting, each seed pair's paired differences, computed once for the table and its verdict."""
    out: dict[str, list[SeedDifference]] = {}
    for setting in dict.fromkeys(s for _, swap, _ in pairs for s in swap.scenes):
        for seed, swap, base in pairs:
            a, b = _paired_scenes(swap, base, setting)
            if not a:
                continue
            sa, sb = scene_values(a, "plain"), scene_values(b, "plain")
            specific = _specific(a) - _specific(b)
            out.setdefault(setting, []).append(
                SeedDifference(
                    seed, swap, base, sa, sb, paired_difference(sa, sb), specific, paired_difference(specific, 0)
                )
            )
    return out


def recipe_table(diffs: dict[str, list[SeedDifference]]) -> list[str]:
    lines = [
        "| setting | training seed | swap run | baseline run | plain target share, swap [95% CI] | baseline "
        "[95% CI] | swap - baseline [95% CI] | Wilcoxon p | on the target itself: swap - baseline [95% CI] | "
        "scenes |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for setting, rows in diffs.items():
        for d in rows:
            share, spec = d.share, d.on_target
            lines.append(
                f"| {setting} | {d.seed} | {d.swap.name} | {d.base.name} | "
                f"{fmt_ci(*bootstrap_mean(d.swap_shares))} | {fmt_ci(*bootstrap_mean(d.base_shares))} | "
                f"{fmt_ci(share.mean, share.low, share.high)} | {fmt_p(share.p)} | "
                f"{fmt_ci(spec.mean, spec.low, spec.high)} | {share.n} |"
            )
        if len(rows) > 1:
            share = paired_difference(np.concatenate([d.swap_shares - d.base_shares for d in rows]), 0)
            spec = paired_difference(np.concatenate([d.specific for d in rows]), 0)
            lines.append(
                f"| {setting} | all {len(rows)} (scene pairs pooled) | | | | | "
                f"{fmt_ci(share.mean, share.low, share.high)} | {fmt_p(share.p)} | "
                f"{fmt_ci(spec.mean, spec.low, spec.high)} | {share.n} |"
            )
    return lines


def recipe_verdict(diffs: dict[str, list[SeedDifference]], n: int) -> list[str]:
    """The recipe table in words, computed from its intervals, with what its ``n`` seed pairs can say."""
    out = []
    for setting, rows in diffs.items():
        up, down = sum(d.share.low > 0 for d in rows), sum(d.share.high < 0 for d in rows)
        out.append(
            f"`{setting}`, {_seeds(len(rows))}: the swap's run has the larger plain target share in {up}, the "
            f"smaller in {down}, no clear difference in {len(rows) - up - down}."
        )
    return [
        " ".join(out),
        "",
        "Each seed's row compares two checkpoints on the same scenes. A pooled row treats the checkpoint pairs as "
        "fixed: it says what these checkpoints do, not yet what the recipe does over training seeds. For that the "
        f"seeds' directions count, and with {_seeds(n)} a two-sided sign test over seeds gives at best "
        f"p = {min(1.0, 2 * 0.5**n):.2g} (6 seeds that agree are needed for p < 0.05). *On the target itself* is "
        "the target's excess over chance minus a distractor's, so a recipe that draws attention onto every block "
        "does not count as looking at the target.",
    ]


def recipe_section(pairs: list[tuple[int, Run, Run]]) -> list[str]:
    """The recipe table and its verdict, as both pages show them."""
    diffs = seed_differences(pairs)
    return [*recipe_table(diffs), "", *recipe_verdict(diffs, len(pairs)), ""]


def _seeds(n: int) -> str:
    return f"{n} training seed{'s' if n != 1 else ''}"


def outcomes(runs: list[Run]) -> list[tuple[Run, str, list[dict], Groups | None]]:
    """(run, setting, scenes, its plain target share in successful w = 1 episodes against failed ones) for every
    run-setting; None where the run is not joined with cells of its checkpoint. Computed once for the table and
    its verdict."""
    return [
        (run, setting, scenes, _outcome(run, setting, scenes)) for run in runs for setting, scenes in run.scenes.items()
    ]


def runs_table(rows: list[tuple[Run, str, list[dict], Groups | None]]) -> list[str]:
    """Every run's plain target share, its excess on the target over a distractor's, and whether the share predicts
    the run's own w = 1 episodes' success (joined by episode seed with its experiment cells)."""
    lines = [
        "| setting | run | counterfactual_prob | plain target share [95% CI] | target excess - distractor "
        "excess [95% CI] (p) | w = 1 success / failure | AUC of the share for success [95% CI] | "
        "Mann-Whitney p | scenes |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for run, setting, scenes, g in rows:
        t = training_run(run)
        spec = paired_difference(*excesses(scenes, "plain"))
        row = (
            f"| {setting} | {run.name} | {'' if t is None else f'{t.counterfactual_prob:g}'} | "
            f"{fmt_ci(*bootstrap_mean(scene_values(scenes, 'plain')))} | "
            f"{fmt_ci(spec.mean, spec.low, spec.high)} ({fmt_p(spec.p)}) | "
        )
        lines.append(
            row
            + (
                "not joined with cells | | | "
                if g is None
                else f"{g.n_yes} / {g.n_no} | {fmt_ci(g.auc, g.auc_low, g.auc_high)} | {fmt_p(g.p)} | "
            )
            + f"{len(scenes)} |"
        )
    return lines


def _outcome(run: Run, setting: str, scenes: list[dict]) -> Groups | None:
    """The plain target share in the run's successful w = 1 episodes against its failed ones (None: not joined)."""
    episodes = run.cells.get(setting, {}).get("w1")
    if not episodes:
        return None
    matched = [s for s in scenes if s["episode_seed"] in episodes]
    ok = np.array([episodes[s["episode_seed"]]["is_success"] for s in matched], dtype=bool)
    share = scene_values(matched, "plain")
    return compare_groups(share[ok], share[~ok])


def runs_verdict(rows: list[tuple[Run, str, list[dict], Groups | None]]) -> str:
    tested = [(run.name, setting, g) for run, setting, _, g in rows if g is not None]
    if not tested:
        return "No run is joined with its cells, so no share is compared with success."
    clear = [(name, setting, g) for name, setting, g in tested if g.auc_low > 0.5 or g.auc_high < 0.5]
    found = "".join(
        f"; {name} on `{setting}`: higher in {'successes' if g.auc > 0.5 else 'failures'}" for name, setting, g in clear
    )
    return (
        f"Does the share predict success? In {len(clear)} of {len(tested)} run-settings the AUC interval "
        f"excludes 0.5 (uncorrected){found}."
    )


def results_section(runs: list[Run], page: str) -> list[str]:
    """The experiment page's summary of the attention page (``page``, a link): the recipes compared seed by seed, and
    whether the share predicts success."""
    pairs = recipe_pairs(runs)
    lines = [
        "## Where the action tokens look",
        "",
        "The target attention share: the part of the action tokens' attention on the guided camera's patches that "
        "falls on the target's (the env's exact mask), in the plain chunk of each scene's first observation, "
        "averaged over Euler steps and layers; one folder per run with a checkpoint, on the first evaluation "
        f"scenes of each setting. Per layer, the guided branches, figures and provenance: [{page}]({page}).",
        "",
    ]
    lines += recipe_section(pairs) if pairs else ["No training seed has an attention run of both recipes yet.", ""]
    return lines + [runs_verdict(outcomes(runs)), ""]
