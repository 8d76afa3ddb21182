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

from .arms import arm_section
from .bases import bases_section
from .cells import (
    RATES,
    CellStats,
    grid_settings_of,
    load_cells,
    matched_seeds,
    pool,
    settings_of,
    split_schedule_sweep,
)
from .claims import comparison, summary
from .figures import save_figure
from .grounding import grounding_section
from .plan import parse_setting
from .provenance import describe
from .schedules import schedule_costs, schedule_section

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


def render(
    stats: list[CellStats],
    config_text: str | None,
    images: dict[str, str],
    train_setting: str | None = "nominal",
    left_out: list[dict] | None = None,
    results_dir: str = DEFAULT_RESULTS,
    config_path: str = DEFAULT_CONFIG,
    report_args: str = "",
    provenance: list[str] | None = None,
    schedules: list[str] | None = None,
    attention: list[str] | None = None,
    arms: list[str] | None = None,
    grounding: list[str] | None = None,
    policy_type: str = "tag_pi0",
) -> str:
    """``images`` maps titles to paths relative to the page; ``report_args`` are this page's report arguments;
    ``provenance`` is its ``provenance_section``; ``attention`` the attention page's summary."""
    n_cells = len(stats)
    lines = [
        f"# Results: TAG on tag_clutter (tiny {policy_type}, CPU)",
        "",
        f"Generated by `python -m lerobot_tag.experiment.report{report_args}` from the evaluation JSON in",
        f"`{results_dir}/` (one file per training run, setting and cell). Do not edit by hand.",
        "",
        f"Training runs in these results: {_runs_line(stats, policy_type)}.",
        "",
        f"{n_cells} cells. Rates pool the episodes of every training seed of a cell; brackets are 95% Wilson",
        "intervals. `process score` is the mean stage reached (reach: approached 0.5, reached 1) ± a 95%",
        "normal interval. Evaluation seeds are held out from the recording seeds. The intervals count",
        "evaluation episodes only, not the spread between training seeds (the last column gives each seed's",
        "success): with one seed per run a difference whose CIs are apart may still be a seed's luck.",
        "",
        *_left_out_line(left_out or []),
        *summary(stats, policy_type),
        "## How these numbers were produced",
        "",
        "```bash",
        "bash scripts/setup.sh",
        "export HF_HUB_OFFLINE=1 MUJOCO_GL=egl",
        "# record, train every run (resumable), evaluate every cell (skips finished ones), write this page:",
        f".venv/bin/lerobot-tag-experiment --config_path={config_path}",
        "```",
        "",
        *(provenance or []),
        *(grounding or []),
    ]
    lines += settings_section(stats, train_setting)
    if config_text:
        lines += [f"`{config_path}`:", "", "```yaml", config_text.rstrip(), "```", ""]
    lines += grid_tables(stats, policy_type)
    modes = sorted({s.mode for s in stats if s.mode})
    suite_mode = "background" if "background" in modes else (modes[0] if modes else None)
    lines += [f"### Per setting (success % [95% CI] / wrong object %; guided columns use `{suite_mode}`)", ""]
    lines += settings_table(stats, suite_mode) + [""]
    lines += sweep_ranking(stats)
    for title, path in images.items():
        lines += [f"![{title}]({path})", ""]
    lines += schedules or []
    lines += arms or []
    lines += attention or []
    lines += ["## Against the paper's claims", ""] + comparison(stats, policy_type)
    return "\n".join(lines) + "\n"


def attention_section(attention_dir: Path, results_dir: Path) -> list[str] | None:
    """The summary of the attention page (``ATTENTION_PAGE``, beside this one) from every run folder there."""
    from ..attention.recipes import results_section
    from ..attention.runs import load_run, run_folders

    folders = run_folders(attention_dir)
    return results_section([load_run(f, results_dir) for f in folders], ATTENTION_PAGE) if folders else None


def write_report(results_dir: Path, docs_path: Path, images_dir: Path, config_path: Path | None = None) -> str:
    main, sweep = split_schedule_sweep(load_cells(results_dir))
    cells, left_out = matched_seeds(main)
    stats = pool(cells)
    config_path = config_path or results_dir.parent / "config.yaml"
    config_text = config_path.read_text() if config_path.is_file() else None
    images = {}
    modes = {s.mode for s in stats if s.mode}

    def link(path: Path) -> str:
        return os.path.relpath(path, docs_path.parent)

    if plot_scale_curves(stats, images_dir / "results_guidance_scale.png"):
        images["success vs guidance scale"] = link(images_dir / "results_guidance_scale.png")
    if plot_settings_bars(
        stats, images_dir / "results_settings.png", "background" if "background" in modes else min(modes, default="")
    ):
        images["success per setting"] = link(images_dir / "results_settings.png")
    train_setting, arms, attention = "nominal", [], None
    if config_text:
        import yaml

        config = yaml.safe_load(config_text) or {}
        train_setting = config.get("train_setting", train_setting)
        if config.get("attention_dir"):  # the attention stage's folders; their page is written beside this one
            attention = attention_section(Path(config["attention_dir"]), results_dir)
        for label, other in (config.get("arms") or {}).items():
            command = f"lerobot-tag-experiment --config_path={Path(other).parent / 'config.yaml'}"
            arms += arm_section(results_dir, Path(other), label, command)
        if config.get("bases"):  # other policy types trained with this recipe: policy type -> results_dir
            own = (main or sweep)[0].get("policy_type", "tag_pi0")
            bases = {own: results_dir, **{b: Path(d) for b, d in config["bases"].items()}}
            commands = {
                b: f"lerobot-tag-experiment --config_path={Path(d).parent / 'config.yaml'}"
                for b, d in config["bases"].items()
            }
            image = images_dir / "results_bases.png"
            arms += bases_section(bases, image, link(image), commands)
    command = f"lerobot-tag-experiment --config_path={config_path}"
    defaults = (Path(DEFAULT_RESULTS), Path(DEFAULT_DOCS), Path(DEFAULT_IMAGES))
    args = "" if (results_dir, docs_path, images_dir) == defaults else f" {results_dir} {docs_path} {images_dir}"
    text = render(
        stats,
        config_text,
        images,
        train_setting,
        left_out,
        results_dir=str(results_dir),
        config_path=str(config_path),
        report_args=args,
        provenance=provenance_section(cells + sweep),
        schedules=schedule_section(main, sweep, schedule_costs()),
        arms=arms,
        grounding=grounding_section(results_dir, command, [c["run"] for c in main + sweep]),
        policy_type=(main or sweep)[0].get("policy_type", "tag_pi0"),
        attention=attention,
    )
    docs_path.parent.mkdir(parents=True, exist_ok=True)
    docs_path.write_text(text)
    print(f"wrote {docs_path} ({len(stats)} cells) and {len(images)} plots under {images_dir}")
    return text


if __name__ == "__main__":
    args = sys.argv[1:]
    write_report(
        Path(args[0]) if args else Path(DEFAULT_RESULTS),
        Path(args[1]) if len(args) > 1 else Path(DEFAULT_DOCS),
        Path(args[2]) if len(args) > 2 else Path(DEFAULT_IMAGES),
    )
