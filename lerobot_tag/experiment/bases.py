"""TAG on several bases side by side: the same recipe trained on tag_pi0, tag_pi05 and tag_smolvla.

Each base has its own results folder (one page pools one policy type); this section reads them all and puts
the questions of the tag_pi0 page to each base under the same protocol: unguided success, the best guided
cell, wrong-object executions, guidance at the paper's w = 1.25 against w = 1, and the swap (prob 0.1 against
the baseline 0, both unguided), every comparison scene by scene with the exact sign test. A base's seeds are
pooled only over the seeds that have every cell compared (as on each base's own page), and each seed's
success is given beside the pool, so that a seed that does not ground is seen as such.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..reporting.figures import save_figure
from ..reporting.pvalues import pval
from ..reporting.stats import changes, effects_difference
from .cells import CellStats, Paired, load_cells, matched_seeds, paired, pool, split_schedule_sweep, versus
from .grounding import load_sensitivity, unmeasured_runs
from .grounding_curve import curve_lines, load_curves, plot_curves
from .sensitivity import GROUNDING_RATIO

SETTINGS = ("d6", "near", "nominal", "lookalike")
PAPER_SCALE = 1.25


def _find(stats: list[CellStats], setting: str, prob: float, scale: float, mode: str | None) -> CellStats | None:
    return next(
        (
            s
            for s in stats
            if (s.setting, s.prob, s.scale, s.mode) == (setting, prob, scale, mode) and s.guided_steps == "all"
        ),
        None,
    )


def _per_seed(s: CellStats) -> str:
    return " / ".join(f"{100 * s.per_seed_success[k]:.0f}" for k in sorted(s.per_seed_success))


def base_cells(results_dir: Path) -> list[dict]:
    """Every cell of a base's results folder; none while it has no cells."""
    return load_cells(Path(results_dir)) if any(Path(results_dir).glob("*/*/*.json")) else []


def base_stats(cells: list[dict]) -> list[CellStats]:
    """A base's every-step cells, pooled over its matched seeds."""
    main, _ = split_schedule_sweep(cells)
    return pool(matched_seeds(main)[0]) if main else []


def no_object(s: CellStats) -> str:
    """The % of episodes that reached no object at all (neither the target nor a wrong one), pooled (each
    seed's): a policy that fails this way cannot steer the arm, whatever it reads of its instruction."""
    by_seed: dict[int, list[bool]] = {}
    for (seed, *_), o in s.outcomes.items():
        by_seed.setdefault(seed, []).append(not o["is_success"] and not o["wrong_object"])
    pooled = [x for v in by_seed.values() for x in v]
    seeds = " / ".join(f"{100 * sum(by_seed[k]) / len(by_seed[k]):.0f}" for k in sorted(by_seed))
    return f"{100 * sum(pooled) / len(pooled):.0f} ({seeds})"


def base_rows(base: str, stats: list[CellStats], prob: float = 0.1) -> list[str]:
    """The table rows of one base: one per setting it has an unguided cell of."""
    rows = []
    for setting in SETTINGS:
        w1 = _find(stats, setting, prob, 1.0, None)
        if w1 is None:
            continue
        guided = [
            s for s in stats if s.setting == setting and s.prob == prob and s.scale != 1.0 and s.guided_steps == "all"
        ]
        best = max(guided, key=lambda s: (s.rate("is_success"), -s.scale), default=None)
        best_txt = "-" if best is None else f"{100 * best.rate('is_success'):.0f} ({best.label})"
        paper = _find(stats, setting, prob, PAPER_SCALE, "background")
        base0 = _find(stats, setting, 0.0, 1.0, None)
        base0_txt = "-" if base0 is None else f"{100 * base0.rate('is_success'):.0f}"
        rows.append(
            f"| `{setting}` | {base} | {len(w1.seeds)} | {100 * w1.rate('is_success'):.0f} ({_per_seed(w1)}) | "
            f"{best_txt} | {100 * w1.rate('wrong_object'):.0f} | {no_object(w1)} | {versus(w1, paper)} | "
            f"{versus(w1, paper, 'wrong_object')} | "
            f"{base0_txt} | {versus(base0, w1)} |"
        )
    return rows


@dataclass(frozen=True)
class Question:
    """One of the paper's claims, asked of every base: ``after`` against ``before`` (each a (prob, scale, mode)
    cell) on ``key``, scene by scene over the settings every base has both cells of."""

    label: str
    paper: str | None  # what the paper reports, in the words of ``verdict`` (None: it does not measure this)
    key: str
    before: tuple[float, float, str | None]
    after: tuple[float, float, str | None]

    @property
    def arms(self) -> list[float]:
        """The training probs the question's cells come from: the after cell's first, one when both share it."""
        return [self.after[0]] if self.before[0] == self.after[0] else [self.after[0], self.before[0]]

    def verdict(self, d: Paired) -> str:
        """``more`` / ``fewer`` when the exact sign test gives p < 0.05, else ``no clear change``."""
        if d.p_value >= 0.05:  # also every tie: a tie's p is 1
            return "no clear change"
        noun = "successes" if self.key == "is_success" else "wrong-object executions"
        return f"{'more' if d.gained > d.lost else 'fewer'} {noun}"


GUIDED = (0.1, PAPER_SCALE, "background")
UNGUIDED = (0.1, 1.0, None)
BASELINE = (0.0, 1.0, None)
QUESTIONS = (
    Question("Guidance at w = 1.25 (background) against w = 1", "more successes", "is_success", UNGUIDED, GUIDED),
    Question(
        "Guidance at w = 1.25 (background) against w = 1, wrong object",
        "fewer wrong-object executions",
        "wrong_object",
        UNGUIDED,
        GUIDED,
    ),
    Question(
        "TAG (the swap in training and w = 1.25) against the baseline (prob 0, w = 1)",
        "more successes",
        "is_success",
        BASELINE,
        GUIDED,
    ),
    Question("The swap alone (prob 0.1 against 0, both w = 1)", None, "is_success", BASELINE, UNGUIDED),
    Question(
        "A static uncond against a real-time one (background against erase, w = 1.25)",
        "more successes",
        "is_success",
        (0.1, PAPER_SCALE, "erase"),
        GUIDED,
    ),
)


def _pair_over(stats: list[CellStats], q: Question, settings: list[str], seeds: set[int]) -> Paired:
    """``q`` scene by scene on the training ``seeds``, summed over ``settings`` (each of which has both cells)."""
    each = [paired(_find(stats, s, *q.before), _find(stats, s, *q.after), q.key, seeds) for s in settings]
    return sum(each[1:], each[0])


def reading_runs(records: dict[str, list[dict]], reads: bool = True) -> dict[str, set[tuple[float, int]]]:
    """Per base, the (prob, training seed) of each run whose sensitivity record (base -> its records) says it
    reads its instruction (``reads``) or does not; runs without a record are in neither."""
    return {
        b: {(r["counterfactual_prob"], r["train_seed"]) for r in rs if r["grounds"] == reads}
        for b, rs in records.items()
    }


def _seeds_text(seeds: list[int], q: Question, non_reading: set[tuple[float, int]]) -> str:
    """The training seeds that the paired test counts, then those among them whose run does not read its
    instruction, each arm's named by its prob when the question compares two arms."""
    blind = {prob: [str(s) for s in seeds if (prob, s) in non_reading] for prob in q.arms}
    named = [", ".join(b) + (f" (prob {prob:g})" if len(q.arms) > 1 else "") for prob, b in blind.items() if b]
    blind_text = f"; not reading its instruction: {'; '.join(named)}" if named else ""
    return f"seed{'s' if len(seeds) > 1 else ''} {', '.join(map(str, seeds))}{blind_text}"


def _with_paper(q: Question, answers: dict[str, Paired], verdicts: dict[str, str], alone: str) -> str:
    """Whether the bases' effects differ (a test of the difference, never a difference of verdicts; ``alone``
    when one base answers), and on which bases the paper's claim is nominally met (exploratory)."""
    if len(verdicts) < 2:
        together = alone
    else:
        p = effects_difference([changes(d.gained, d.lost, d.pairs) for d in answers.values()])
        test = "Welch" if len(answers) == 2 else "Alexander-Govern"
        same = len(set(verdicts.values())) == 1
        if p < 0.05:
            together = f"The bases' effects differ ({test} test of the difference of the effects, p {pval(p)})."
        elif same:
            together = f"The bases agree: {next(iter(verdicts.values()))} (difference of the effects p {pval(p)})."
        else:
            together = (
                "Their verdicts differ, but their effects do not differ significantly (a test of the "
                f"difference of the effects, {test}, p {pval(p)})."
            )
    if q.paper is None:
        return f"{together} The paper does not measure this alone."
    met = [b for b, v in verdicts.items() if v == q.paper]
    if not met:
        return f"{together} No base here shows the paper's claim ({q.paper}) at p < 0.05."
    return (
        f"{together} Nominally (p < 0.05 per base, uncorrected; the primary claims are on the page's top), "
        f"{q.paper} on {' and '.join(met)}."
    )


def agreement(
    measured: dict[str, list[CellStats]],
    non_reading: dict[str, set[tuple[float, int]]] | None = None,
    reading: dict[str, set[tuple[float, int]]] | None = None,
) -> list[str]:
    """Markdown bullets: each question's scene-paired answer per base, pooled over the settings that every base
    with both cells has, then whether the bases agree with each other and with the paper. Each base's seeds are
    named, and among them those that ``non_reading`` (see :func:`reading_runs`) says do not read the instruction,
    so that an answer pooled from seeds at chance is not taken for the base's. With ``reading`` (the same, of the
    runs that read), only the seeds whose runs read (both arms' runs, where a question compares two) are paired,
    so that a difference between bases can be told from a difference in which of their runs learnt to read; a
    base without such a seed is named as such."""
    non_reading = non_reading or {}
    lines = []
    for q in QUESTIONS:
        have = {
            b: [s for s in SETTINGS if _find(st, s, *q.before) and _find(st, s, *q.after)] for b, st in measured.items()
        }
        have = {b: s for b, s in have.items() if s}
        if not have:
            continue
        common = [s for s in SETTINGS if all(s in v for v in have.values())]
        if not common:
            each = "; ".join(f"{b}: {', '.join(s)}" for b, s in have.items())
            lines.append(f"- **{q.label}**: no setting has these cells on every base ({each}).")
            continue
        seeds, unread = {}, []  # unread: bases without a seed to pair
        for b in have:
            shared = sorted(
                set(_find(measured[b], common[0], *q.before).seeds) & set(_find(measured[b], common[0], *q.after).seeds)
            )
            if reading is not None:
                shared = [s for s in shared if all((prob, s) in reading.get(b, set()) for prob in q.arms)]
            if shared:
                seeds[b] = shared
            else:
                unread.append(b)
        answers = {b: _pair_over(measured[b], q, common, set(s)) for b, s in seeds.items()}
        verdicts = {b: q.verdict(d) for b, d in answers.items()}
        each = "; ".join(
            f"{b} ({_seeds_text(seeds[b], q, non_reading.get(b, set()))}) +{d.gained} / -{d.lost} "
            f"(p {pval(d.p_value)}): {verdicts[b]}"
            for b, d in answers.items()
        )
        unevaluated = sorted(set(measured) - set(have))
        if reading is None:
            alone, unpaired = "Only one base has these cells.", "No seed has both cells"
        else:
            alone, unpaired = "Only one base has a reading seed here.", "Without a seed whose runs are measured to read"
        said = [f"{each}. {_with_paper(q, answers, verdicts, alone)}"] if answers else []
        said += [f"{unpaired}: {', '.join(unread)}."] * bool(unread)
        said += [f"Not evaluated: {', '.join(unevaluated)}."] * bool(unevaluated)
        over = f" (scenes gained / lost over {', '.join(common)})" if answers else ""
        lines.append(f"- **{q.label}**{over}: {' '.join(said)}")
    return lines


def grounding_lines(records: dict[str, list[dict]], cells: dict[str, list[dict]]) -> list[str]:
    """Per base, which training runs read their instruction (its sensitivity records), so that a pool dragged
    towards chance by a seed that never grounded is seen as such; then its runs with cells but no record."""
    lines = []
    for base, base_records in records.items():
        runs = [
            f"{r['run']} {'yes' if r['grounds'] else '**no**'} ({r['instruction_change'] / r['chunk_norm']:.2f})"
            for r in base_records
        ]
        unmeasured = unmeasured_runs(base_records, [c["run"] for c in cells[base]])
        if unmeasured:  # e.g. a run whose checkpoint was lost before the sensitivity stage existed
            runs.append(f"not measured: {', '.join(unmeasured)}")
        lines.append(f"- {base}: {'; '.join(runs) or 'not measured'}")
    return lines


def plot_bases(all_stats: dict[str, list[CellStats]], path: Path, mode: str = "background") -> bool:
    """Success against the guidance scale, one line per base, one panel per setting with a sweep."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    settings = [
        s
        for s in SETTINGS
        if any(
            sum(c.setting == s and c.prob > 0 and c.scale != 1.0 and c.mode == mode for c in stats) > 1
            for stats in all_stats.values()
        )
    ]
    if not settings:
        return False
    fig, axes = plt.subplots(1, len(settings), figsize=(5.5 * len(settings), 4), squeeze=False)
    for ax, setting in zip(axes[0], settings, strict=True):
        for base, stats in all_stats.items():
            curve = sorted(
                (
                    c
                    for c in stats
                    if c.setting == setting
                    and c.prob > 0
                    and c.guided_steps == "all"
                    and (c.scale == 1.0 or c.mode == mode)
                ),
                key=lambda c: c.scale,
            )
            if len(curve) < 2:
                continue
            y = [100 * c.rate("is_success") for c in curve]
            err = [
                [100 * c.rate("is_success") - 100 * c.interval("is_success")[0] for c in curve],
                [100 * c.interval("is_success")[1] - 100 * c.rate("is_success") for c in curve],
            ]
            ax.errorbar(
                [c.scale for c in curve],
                y,
                yerr=err,
                marker="o",
                capsize=3,
                label=f"{base} ({len(curve[0].seeds)} seeds)",
            )
        ax.set_xscale("log")
        ax.set_xlabel(f"guidance scale w ({mode}; log)")
        ax.set_ylabel("success % (95% Wilson CI)")
        ax.set_title(setting)
        ax.legend(fontsize=8)
    save_figure(fig, path)
    return True


def bases_section(
    bases: dict[str, Path],
    image: Path | None = None,
    image_link: str | None = None,
    commands: dict[str, str] | None = None,
) -> list[str]:
    """Markdown lines comparing the bases (policy type -> results folder); each base without cells gets the
    command that makes them. ``image`` is where the scale-curve plot goes, ``image_link`` how the page links it."""
    title = "## Does TAG's effect depend on the base?"
    # read once, for the tables, the agreement lines and the grounding list
    cells = {base: base_cells(d) for base, d in bases.items()}
    records = {base: load_sensitivity(Path(d)) for base, d in bases.items()}
    measured = {b: s for b, c in cells.items() if (s := base_stats(c))}
    lines = [title, ""]
    missing = [b for b in bases if b not in measured]
    if not measured or len(measured) < 2:
        lines += ["Not enough bases evaluated yet to compare (this needs two).", ""]
    for b in missing:
        command = (commands or {}).get(b, "")
        lines.append(f"- {b}: not evaluated yet" + (f": `{command}` trains and evaluates it." if command else "."))
    if len(measured) < 2:
        return lines + [""]
    lines += [""] * bool(missing) + [
        "The same 600 demonstrations, training recipe and held-out scenes for every base, tiny size, "
        "counterfactual prob 0.1 unless a column says otherwise. `unguided`: success % at w = 1, pooled (each "
        "seed's); `best guided`: the best every-step cell; `no object`: % of episodes that reached neither the "
        "target nor another object (timed out), pooled (each seed's); `w = 1.25 vs w = 1`: scenes the paper's "
        "guidance gained / lost (success, then wrong object), background; `swap`: w = 1 of prob 0.1 against the "
        "baseline prob 0, scene by scene. p: exact sign test.",
        "",
        "| setting | base | seeds | unguided | best guided | wrong object (w = 1) | no object (w = 1) | "
        "w = 1.25 vs w = 1: success | w = 1.25 vs w = 1: wrong object | baseline (prob 0) | swap vs baseline |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    rows = {b: base_rows(b, s) for b, s in measured.items()}
    for setting in SETTINGS:
        lines += [r for b in measured for r in rows[b] if r.startswith(f"| `{setting}` |")]
    non_reading = reading_runs(records, reads=False)
    lines += [
        "",
        "Where the bases agree and where they differ, against the paper's claims (exact sign test on the "
        "discordant scenes; a change counts at p < 0.05):",
        "",
        *agreement(measured, non_reading),
        "",
        "The same questions over only the training seeds whose runs read their instruction (sensitivity "
        "ratio 0.3 or more; both arms' runs where a question compares two), so that a difference between "
        "the bases can be told from a difference in which of their runs learnt to read:",
        "",
        *agreement(measured, reading=reading_runs(records)),
        "",
        "Does each run read its instruction (sensitivity ratio; yes at 0.3 or more)?",
        "",
        *grounding_lines(records, cells),
        "",
    ]
    lines += training_lines(bases, records, image, image_link)
    if image is not None and plot_bases(measured, image):
        lines += [f"![success against the guidance scale, per base]({image_link or image})", ""]
    return lines


def training_lines(
    bases: dict[str, Path], records: dict[str, list[dict]], image: Path | None, image_link: str | None = None
) -> list[str]:
    """Each run's ratio over training (experiment/grounding_curve.py), then the measured runs without one; the
    plot goes beside ``image``, linked beside ``image_link``."""
    curves = [c for d in bases.values() for c in load_curves(Path(d))]
    if not curves:
        return []
    have = {c["run"] for c in curves}
    without = sorted(r["run"] for rs in records.values() for r in rs if r["run"] not in have)
    lines = [
        "The same ratio at each checkpoint that training kept: is a run below the threshold still rising at "
        "its last step, or flat?",
        "",
        *curve_lines(curves),
    ]
    if without:
        lines.append(f"- no curve (training checkpoints gone before it was measured): {', '.join(without)}")
    lines.append("")
    plot = image.with_name(f"{image.stem}_grounding.png") if image is not None else None
    if plot is not None and plot_curves(curves, plot, GROUNDING_RATIO):
        link = Path(image_link).with_name(plot.name).as_posix() if image_link else plot.as_posix()
        lines += [f"![sensitivity ratio over training, per run]({link})", ""]
    return lines
