"""``docs/results.md`` and its plots, generated from the per-cell evaluation JSON alone.

Rates pool the episodes of every training seed of a cell and carry 95% Wilson intervals; the
process score carries a normal-approximation interval. Nothing here is typed by hand: the paper
comparison at the end is computed from the same numbers, so it says what they show, and a Provenance
table says which checkpoint and software each run's cells came from (pooling refuses a run whose
cells of one setting came from different checkpoints).

    python -m lerobot_tag.experiment.report [results_dir] [docs/results.md] [docs/images]
"""

from __future__ import annotations

import os
import sys
from collections import defaultdict
from pathlib import Path

from ..attention.section import AttentionSummary
from ..envs.settings import parse_setting
from ..reporting.figures import save_figure
from ..reporting.page import PageContext, Section, render_page
from ..reporting.provenance import describe
from ..reporting.verdict import RULE_TEXT, describe_unit
from ..reporting.verdict import table as verdict_table
from .arms import arm_section
from .bases import bases_section
from .cells import (
    RATES,
    CellStats,
    grid_settings_of,
    guider_sweep,
    load_cells,
    matched_seeds,
    pool,
    settings_of,
    split_schedule_sweep,
)
from .claims import comparison, summary
from .grounding import grounding_section
from .guider_sweep import guider_section
from .schedules import schedule_costs, schedule_section
from .verdicts import page_verdicts

DEFAULT_RESULTS, DEFAULT_DOCS, DEFAULT_IMAGES = "experiments/tag_clutter_10k/results", "docs/results.md", "docs/images"
DEFAULT_CONFIG = "experiments/tag_clutter_10k/config.yaml"
ATTENTION_PAGE = "attention.md"  # beside the results page, written by the report stage (attention/report.py)


def _row(s: CellStats, first: str) -> str:
    rates = " | ".join(s.fmt(k) for k in RATES)
    seeds = ", ".join(f"{100 * s.per_seed_success[k]:.0f}" for k in s.seeds)
    return f"| {first} | {rates} | {s.process_mean:.2f} ± {s.process_half:.2f} | {s.n} | {len(s.seeds)} ({seeds}) |"


HEADER = (
    "| {first} | success % [95% CI] | wrong object % | near miss % | process score | episodes | "
    "seeds (success % each) |\n|---|---|---|---|---|---|---|"
)


def _training_name(prob: float, policy: str) -> str:
    return (
        f"baseline (plain {policy.removeprefix('tag_')} training, prob 0)"
        if prob == 0
        else f"{policy} (counterfactual_prob {prob:g})"
    )


def grid_tables(stats: list[CellStats], policy: str) -> list[str]:
    lines = []
    for setting in grid_settings_of(stats):
        lines += [f"### Guidance sweep: `{setting}`", "", HEADER.format(first="training, guidance")]
        for s in stats:
            if s.setting == setting:
                lines.append(_row(s, f"{_training_name(s.prob, policy)}, {s.label}"))
        lines.append("")
    return lines


def _series_label(prob: float, scale: float, mode: str | None) -> str:
    """A (training, cell) column of the per-setting table and bar plot."""
    return ("baseline" if prob == 0 else f"tag p={prob:g}") + (", w=1" if scale == 1 else f", w={scale:g} {mode}")


def settings_table(stats: list[CellStats], mode: str) -> list[str]:
    """One row per setting: baseline, tag_pi0 unguided, tag_pi0 at each guided scale of ``mode``."""
    columns: list[tuple[float, float, str | None]] = []
    for s in stats:
        key = (s.prob, s.scale, s.mode)
        if (s.scale == 1.0 or s.mode == mode) and key not in columns:
            columns.append(key)
    columns.sort(key=lambda k: (-k[0] if k[0] == 0 else 1, k[1]))
    by = {(s.setting, s.prob, s.scale, s.mode): s for s in stats}
    settings = settings_of(stats)
    titles = [_series_label(p, w, m) for p, w, m in columns]
    # The seed sets side by side: a row that pools other seeds per arm is not a matched comparison.
    arms = sorted({p for p, _, _ in columns}, key=lambda p: (p != 0, p))
    seeds_title = "training seeds (" + " / ".join("baseline" if p == 0 else f"tag p={p:g}" for p in arms) + ")"
    lines = ["| setting | " + " | ".join(titles) + f" | {seeds_title} |", "|---" * (len(columns) + 2) + "|"]
    for name in settings:
        cells = []
        for p, w, m in columns:
            s = by.get((name, p, w, m))
            cells.append("—" if s is None else f"{s.fmt('is_success')} / {100 * s.rate('wrong_object'):.0f}")
        seeds = [by.get((name, p, 1.0, None)) for p in arms]
        cells.append(" / ".join("—" if s is None else ", ".join(map(str, s.seeds)) for s in seeds))
        lines.append(f"| `{name}` | " + " | ".join(cells) + " |")
    return lines


def sweep_ranking(stats: list[CellStats]) -> list[str]:
    """The baseline sweep the guidance grid's settings are picked from: settings ranked by the
    baseline's wrong-object rate at w = 1 (where grounding fails, TAG has something to fix)."""
    base = sorted(
        (s for s in stats if s.prob == 0 and s.scale == 1.0), key=lambda s: (-s.rate("wrong_object"), s.setting)
    )
    if not base:
        return []
    ranked = "; ".join(
        f"`{s.setting}` {100 * s.rate('wrong_object'):.0f}% (success {100 * s.rate('is_success'):.0f}%)" for s in base
    )
    return [
        (
            f"Baseline sweep, settings by the baseline's wrong-object rate at w = 1 ({len(base[0].seeds)} "
            f"seed(s), {base[0].n} episodes each): {ranked}."
        ),
        "",
    ]


def plot_scale_curves(stats: list[CellStats], path: Path) -> bool:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    settings = grid_settings_of(stats)
    if not settings:
        return False
    # A second row draws each training seed apart when a curve pools several: pooled rates can hide
    # seeds that behave differently (one that grounds, one that does not).
    several = any(len(s.seeds) > 1 for s in stats if s.setting in settings and s.prob > 0)
    rows = 2 if several else 1
    fig, axes = plt.subplots(rows, len(settings), figsize=(5.5 * len(settings), 4 * rows), squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    styles = ["-", "--", ":", "-."]
    for col, setting in enumerate(settings):
        ax = axes[0][col]
        curves = _mode_curves(stats, setting)
        for i, (prob, mode, curve) in enumerate(curves):
            x = [s.scale for s in curve]
            y = [100 * s.rate("is_success") for s in curve]
            err = [
                [100 * (s.rate("is_success") - s.interval("is_success")[0]) for s in curve],
                [100 * (s.interval("is_success")[1] - s.rate("is_success")) for s in curve],
            ]
            ax.errorbar(
                x, y, yerr=err, marker="o", capsize=3, color=colours[i % len(colours)], label=f"{mode} (p={prob:g})"
            )
        base = next((s for s in stats if s.setting == setting and s.prob == 0 and s.scale == 1.0), None)
        if base is not None:
            ax.axhline(100 * base.rate("is_success"), color="gray", ls="--", label="baseline (prob 0, w=1)")
        _scale_axes(ax, stats, setting, "success % (95% Wilson CI)", setting)
        if several:
            ax = axes[1][col]
            seeds = sorted({seed for _, _, curve in curves for s in curve for seed in s.seeds})
            if len(seeds) < 2:
                ax.axis("off")
                ax.text(0.5, 0.5, f"{setting}: one training seed, the curve above", ha="center", transform=ax.transAxes)
                continue
            for i, (_prob, mode, curve) in enumerate(curves):
                for j, seed in enumerate(seeds):
                    points = [(s.scale, 100 * s.per_seed_success[seed]) for s in curve if seed in s.per_seed_success]
                    ax.plot(
                        *zip(*points, strict=True),
                        marker=".",
                        color=colours[i % len(colours)],
                        ls=styles[j % len(styles)],
                        label=f"{mode}, seed {seed}" if i == 0 or j == 0 else None,
                    )
            _scale_axes(ax, stats, setting, "success % (each seed alone)", f"{setting}: each training seed")
    save_figure(fig, path)
    return True


def _mode_curves(stats: list[CellStats], setting: str) -> list[tuple[float, str, list[CellStats]]]:
    """(prob, mode, cells by scale with the unguided cell first) for each guided run of a setting."""
    out = []
    for prob in sorted({s.prob for s in stats if s.prob > 0}):
        cells = [s for s in stats if s.setting == setting and s.prob == prob]
        unguided = [s for s in cells if s.scale == 1.0]
        for mode in sorted({s.mode for s in cells if s.mode}):
            out.append((prob, mode, sorted(unguided + [s for s in cells if s.mode == mode], key=lambda s: s.scale)))
    return out


def _scale_axes(ax, stats: list[CellStats], setting: str, ylabel: str, title: str) -> None:
    ax.set_xscale("log")
    ticks = sorted({s.scale for s in stats if s.setting == setting})
    ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
    ax.minorticks_off()
    ax.set_xlabel("guidance scale w")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=7)


def plot_settings_bars(stats: list[CellStats], path: Path, mode: str) -> bool:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    settings = settings_of(stats)
    series = sorted(
        {(s.prob, s.scale, s.mode) for s in stats if s.scale == 1.0 or s.mode == mode}, key=lambda k: (k[0] != 0, k[1])
    )
    if len(settings) < 2 or not series:
        return False
    by = {(s.setting, s.prob, s.scale, s.mode): s for s in stats}
    fig, ax = plt.subplots(figsize=(max(6, 1.3 * len(settings) * len(series) / 2), 4))
    width = 0.8 / len(series)
    for i, (p, w, m) in enumerate(series):
        xs, ys, lo, hi = [], [], [], []
        for j, name in enumerate(settings):
            s = by.get((name, p, w, m))
            if s is None:
                continue
            r, (a, b) = s.rate("is_success"), s.interval("is_success")
            xs.append(j + (i - (len(series) - 1) / 2) * width)
            ys.append(100 * r)
            lo.append(100 * (r - a))
            hi.append(100 * (b - r))
        ax.bar(xs, ys, width, yerr=[lo, hi], capsize=2, label=_series_label(p, w, m))
    ax.set_xticks(range(len(settings)), settings, rotation=20)
    ax.set_ylabel("success % (95% Wilson CI)")
    ax.legend(fontsize=8)
    save_figure(fig, path)
    return True


def _runs_line(stats: list[CellStats], policy: str) -> str:
    seeds: dict[float, set[int]] = defaultdict(set)
    for s in stats:
        seeds[s.prob].update(s.seeds)
    parts = [f"{_training_name(p, policy)}: seeds {sorted(seeds[p])}" for p in sorted(seeds, reverse=True)]
    if 0.0 not in seeds:
        parts.append("baseline (prob 0): none yet")
    return "; ".join(parts)


def settings_section(stats: list[CellStats], train_setting: str | None) -> list[str]:
    """What each evaluated setting is, and which one the training demonstrations come from."""
    lines = ["### Settings", "", "| setting | scenes |", "|---|---|"]
    for name in settings_of(stats):
        note = " (the training distribution)" if name == train_setting else ""
        lines.append(f"| `{name}` | {parse_setting(name).description}{note} |")
    return lines + [""]


def _left_out_line(left_out: list[dict]) -> list[str]:
    if not left_out:
        return []
    runs = defaultdict(set)
    for c in left_out:
        runs[c["run"]].add(c["setting"]["name"])
    listed = "; ".join(f"{run} on {', '.join(sorted(s))}" for run, s in sorted(runs.items()))
    return [
        (f"Left out until their seed has every cell of the setting ({len(left_out)} of the saved cells): {listed}."),
        "",
    ]


def provenance_section(cells: list[dict]) -> list[str]:
    """Per training run, the checkpoint and software its pooled cells came from (each value with its
    cell count when a run's cells differ)."""
    runs: dict[str, list[dict]] = defaultdict(list)
    for c in sorted(cells, key=lambda c: (-c["counterfactual_prob"], c["train_seed"])):
        runs[c["run"]].append(describe(c))
    if not runs:
        return []
    fields = list(next(iter(runs.values()))[0])
    lines = [
        "### Provenance",
        "",
        "What each run's cells were evaluated from: the checkpoint (sha256 of `model.safetensors`) and its "
        "training config (sha256 of `train_config.json`), first 12 hex digits, and the software, commit, "
        "CPU and torch threads of the evaluation. `unrecorded`: not captured when the cell was evaluated; "
        "`backfilled`: credited afterwards (each cell's JSON says how that was checked).",
        "",
        "| run | cells | " + " | ".join(fields) + " |",
        "|---" * (len(fields) + 2) + "|",
    ]
    for run, described in runs.items():
        row = []
        for f in fields:
            counts: dict[str, int] = defaultdict(int)
            for d in described:
                counts[d[f]] += 1
            row.append(next(iter(counts)) if len(counts) == 1 else ", ".join(f"{v} ({n})" for v, n in counts.items()))
        lines.append(f"| {run} | {len(described)} | " + " | ".join(row) + " |")
    return lines + [""]


# --- the page: a list of sections ------------------------------------------------------------------------
class Header(Section):
    def render(self, ctx: PageContext) -> list[str]:
        defaults = (Path(DEFAULT_RESULTS), Path(DEFAULT_DOCS), Path(DEFAULT_IMAGES))
        given = (ctx.results_dir, ctx.docs_path, ctx.images_dir)
        args = "" if given == defaults or ctx.docs_path is None else " " + " ".join(map(str, given))
        return [
            f"# Results: TAG on tag_clutter (tiny {ctx.policy_type}, CPU)",
            "",
            f"Generated by `python -m lerobot_tag.experiment.report{args}` from the evaluation JSON in",
            f"`{ctx.results_dir}/` (one file per training run, setting and cell). Do not edit by hand.",
            "",
            f"Training runs in these results: {_runs_line(ctx.stats, ctx.policy_type)}.",
            "",
            f"{len(ctx.stats)} cells. Rates pool the episodes of every training seed of a cell; brackets are 95% "
            "Wilson",
            "intervals. `process score` is the mean stage reached (reach: approached 0.5, reached 1) ± a 95%",
            "normal interval. Evaluation seeds are held out from the recording seeds. The intervals count",
            "evaluation episodes only, not the spread between training seeds (the last column gives each seed's",
            "success): with one seed per run a difference whose CIs are apart may still be a seed's luck.",
            "",
            *_left_out_line(ctx.left_out),
        ]


class WhatHolds(Section):
    """The verdict of each primary claim of the config (``primary_claims``), first on the page."""

    def render(self, ctx: PageContext) -> list[str]:
        claims = ctx.config.get("primary_claims")
        if not claims:
            return []
        results = ctx.data.get("verdicts")
        if results is None:
            results = page_verdicts(claims, ctx.results_dir, ctx.folders("arms"), ctx.folders("bases"))
            ctx.data["verdicts"] = results
        return ["## What holds", "", *verdict_table(results), "", RULE_TEXT, ""]


class Summary(Section):
    def render(self, ctx: PageContext) -> list[str]:
        lines = summary(ctx.stats, ctx.policy_type)
        if lines:
            lines[0] = "## Summary (exploratory)"
        return lines


class HowProduced(Section):
    def render(self, ctx: PageContext) -> list[str]:
        config_path = ctx.config_path or Path(DEFAULT_CONFIG)
        return [
            "## How these numbers were produced",
            "",
            "```bash",
            "bash scripts/setup.sh",
            "export HF_HUB_OFFLINE=1 MUJOCO_GL=egl",
            "# record, train every run (resumable), evaluate every cell (skips finished ones), write this page:",
            f".venv/bin/lerobot-tag-experiment --config_path={config_path}",
            "```",
            "",
        ]


class Provenance(Section):
    def render(self, ctx: PageContext) -> list[str]:
        return provenance_section(ctx.cells + ctx.sweep)


class Grounding(Section):
    def render(self, ctx: PageContext) -> list[str]:
        if ctx.docs_path is None:  # a page rendered from pooled stats alone
            return []
        command = f"lerobot-tag-experiment --config_path={ctx.config_path}"
        runs = [c["run"] for c in ctx.cells + ctx.left_out + ctx.sweep]  # every run with cells, matched or not
        return grounding_section(ctx.results_dir, command, runs)


class Settings(Section):
    def render(self, ctx: PageContext) -> list[str]:
        lines = settings_section(ctx.stats, ctx.config.get("train_setting", "nominal"))
        if ctx.config_text:
            config_path = ctx.config_path or Path(DEFAULT_CONFIG)
            lines += [f"`{config_path}`:", "", "```yaml", ctx.config_text.rstrip(), "```", ""]
        return lines


class Tables(Section):
    """The guidance sweeps, the per-setting table, the baseline sweep's ranking and the plots."""

    def render(self, ctx: PageContext) -> list[str]:
        stats = ctx.stats
        lines = grid_tables(stats, ctx.policy_type)
        modes = sorted({s.mode for s in stats if s.mode})
        suite_mode = "background" if "background" in modes else (modes[0] if modes else None)
        lines += [f"### Per setting (success % [95% CI] / wrong object %; guided columns use `{suite_mode}`)", ""]
        lines += settings_table(stats, suite_mode) + [""]
        lines += sweep_ranking(stats)
        for title, path in ctx.data.get("images", {}).items():
            lines += [f"![{title}]({path})", ""]
        return lines


class Schedules(Section):
    def render(self, ctx: PageContext) -> list[str]:
        return schedule_section(ctx.cells, ctx.sweep, schedule_costs()) if ctx.docs_path else []


class GuiderSweep(Section):
    """The guidance variants against TAG's default rule (``EvalPlan.guiders``)."""

    def render(self, ctx: PageContext) -> list[str]:
        return guider_section(ctx.data.get("guider_cells", []), ctx.cells + ctx.left_out + ctx.sweep)


class Arms(Section):
    def render(self, ctx: PageContext) -> list[str]:
        lines = []
        for label, other in ctx.folders("arms").items():
            command = f"lerobot-tag-experiment --config_path={other.parent / 'config.yaml'}"
            lines += arm_section(ctx.results_dir, other, label, command)
        return lines


class Bases(Section):
    """Other policy types trained with this recipe (``bases``: policy type -> results_dir)."""

    def render(self, ctx: PageContext) -> list[str]:
        others = ctx.folders("bases")
        if not others:
            return []
        bases = {ctx.policy_type: ctx.results_dir, **others}
        commands = {b: f"lerobot-tag-experiment --config_path={d.parent / 'config.yaml'}" for b, d in others.items()}
        image = ctx.images_dir / "results_bases.png"
        return bases_section(bases, image, ctx.link(image), commands)


class Comparison(Section):
    def render(self, ctx: PageContext) -> list[str]:
        return ["## Against the paper's claims (exploratory, per setting)", ""] + comparison(ctx.stats, ctx.policy_type)


def results_page(attention: Section | None = None) -> list[Section]:
    """The sections of a results page, in order; ``attention``: the attention tool's summary section."""
    return [
        Header(),
        WhatHolds(),
        Summary(),
        HowProduced(),
        Provenance(),
        Grounding(),
        Settings(),
        Tables(),
        Schedules(),
        GuiderSweep(),
        Arms(),
        Bases(),
        *([attention] if attention is not None else []),
        Comparison(),
    ]


def render(ctx: PageContext, sections: list[Section] | None = None) -> str:
    return render_page(sections if sections is not None else results_page(), ctx)


def stats_context(stats: list[CellStats], **config) -> PageContext:
    """A page context of pooled stats alone (no folders, no plots), e.g. to render a page of synthetic cells."""
    return PageContext(results_dir=Path(DEFAULT_RESULTS), stats=stats, config=config)


def page_context(
    results_dir: Path, docs_path: Path, images_dir: Path, config_path: Path | None = None, draw_to: Path | None = None
) -> PageContext:
    """The context of the page of ``results_dir``: its cells (seeds matched), its config, its plots drawn (into
    ``images_dir``, or ``draw_to`` when given, e.g. to check a page without touching its images)."""
    every = load_cells(results_dir)
    main, sweep = split_schedule_sweep(every)
    cells, left_out = matched_seeds(main)
    stats = pool(cells)
    config_path = config_path or results_dir.parent / "config.yaml"
    config_text = config_path.read_text() if config_path.is_file() else None
    import yaml

    config = (yaml.safe_load(config_text) or {}) if config_text else {}
    ctx = PageContext(
        results_dir=results_dir,
        config=config,
        config_path=config_path,
        config_text=config_text,
        docs_path=docs_path,
        images_dir=images_dir,
        cells=cells,
        stats=stats,
        sweep=sweep,
        left_out=left_out,
        policy_type=(main or sweep)[0].get("policy_type", "tag_pi0"),
    )
    images, modes, drawn = {}, {s.mode for s in stats if s.mode}, draw_to or images_dir
    if plot_scale_curves(stats, drawn / "results_guidance_scale.png"):
        images["success vs guidance scale"] = ctx.link(images_dir / "results_guidance_scale.png")
    bars_mode = "background" if "background" in modes else min(modes, default="")
    if plot_settings_bars(stats, drawn / "results_settings.png", bars_mode):
        images["success per setting"] = ctx.link(images_dir / "results_settings.png")
    ctx.data["images"] = images
    ctx.data["guider_cells"] = guider_sweep(every)
    return ctx


README_START, README_END = "<!-- what-holds: generated -->", "<!-- /what-holds -->"


def readme_block(results: list, page: str) -> list[str]:
    """The README's short "what holds": each primary claim's verdict and effect, linking to the page's table."""
    lines = []
    for v in results:
        if v.estimate is None:
            lines.append(f"- **{v.verdict}**: {v.spec.text} ({v.reason}).")
            continue
        e = v.estimate
        effect = f"{100 * e.effect:+.1f} points [{100 * e.low:+.1f}, {100 * e.high:+.1f}]"
        lines.append(f"- **{v.verdict}**: {v.spec.text}: {effect}, {describe_unit(e)}.")
    return [*lines, "", f"Each row with its test and correction: [What holds]({page}#what-holds)."]


def update_readme(readme: Path, block: list[str]) -> str:
    """``readme`` with the text between its what-holds markers replaced by ``block`` (the markers must be there)."""
    text = readme.read_text()
    if README_START not in text or README_END not in text:
        raise ValueError(f"{readme} has no {README_START} ... {README_END} block to write the verdicts into.")
    head, rest = text.split(README_START, 1)
    return head + README_START + "\n" + "\n".join(block) + "\n" + README_END + rest.split(README_END, 1)[1]


def page_text(ctx: PageContext) -> str:
    attention = AttentionSummary(ATTENTION_PAGE) if ctx.config.get("attention_dir") else None
    return render(ctx, results_page(attention))


def write_report(results_dir: Path, docs_path: Path, images_dir: Path, config_path: Path | None = None) -> str:
    ctx = page_context(results_dir, docs_path, images_dir, config_path)
    text = page_text(ctx)
    docs_path.parent.mkdir(parents=True, exist_ok=True)
    docs_path.write_text(text)
    print(f"wrote {docs_path} ({len(ctx.stats)} cells) and {len(ctx.data['images'])} plots under {images_dir}")
    readme = ctx.config.get("readme")
    if readme and ctx.data.get("verdicts"):  # the project's main page also writes the README's summary of it
        block = readme_block(ctx.data["verdicts"], os.path.relpath(docs_path, Path(readme).parent))
        Path(readme).write_text(update_readme(Path(readme), block))
        print(f"wrote the verdicts into {readme}")
    return text


if __name__ == "__main__":
    args = sys.argv[1:]
    write_report(
        Path(args[0]) if args else Path(DEFAULT_RESULTS),
        Path(args[1]) if len(args) > 1 else Path(DEFAULT_DOCS),
        Path(args[2]) if len(args) > 2 else Path(DEFAULT_IMAGES),
    )
