"""An attention page (``attention.md``) and its figures, generated from ``lerobot-tag-attention`` run folders alone.

    python -m lerobot_tag.attention.report run_dir [run_dir ...]          # <first run_dir>/report/attention.md
    python -m lerobot_tag.attention.report run_dir [run_dir ...] --docs   # the project's docs/attention.md

By default the page goes to ``report/attention.md`` inside the first run folder, its figures to ``report/images/``;
``--docs`` writes the project's page instead, ``docs/attention.md`` and ``docs/images/`` (from the repository's
root), and ``--output`` / ``--images`` name any other place.

Each scene's target share is joined, by episode seed, with that episode's outcome in the experiment's
committed cell JSONs (``<results>/<run>/<setting>/w1.json`` for the plain chunk, ``w<scale>_<mode>.json``
for the guided one; only cells of the run's own checkpoint), so the question "does the share predict
success?" is answered per cell. With several run folders (the same scenes, other checkpoints: the prob 0
baselines, other seeds), the two training recipes are compared seed by seed, paired by scene, and every
run gets its own row (attention/recipes.py).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np

from ..reporting.figures import save_figure
from ..reporting.pvalues import collecting
from ..reporting.stats import wilson
from .cli import load_images
from .recipes import outcomes, recipe_pairs, recipe_section, runs_table, runs_verdict
from .runs import Run, chance_shares, excess, excesses, fmt_ci, fmt_p, load_run, scene_values, target_margin
from .stats import bootstrap_mean, compare_groups, paired_difference

DEFAULT_RUN = "experiments/tag_clutter_10k/attention/prob0.1_seed1"
DEFAULT_RESULTS = "experiments/tag_clutter_10k/results"
REPORT_DIR = "report"  # the page's default folder, inside the first run folder
DOCS_PAGE, DOCS_IMAGES = Path("docs/attention.md"), Path("docs/images")  # with --docs: the project's page
BRANCH_LABELS = {"plain": "w = 1 (plain)", "cond": "guided, cond (real image)", "uncond": "guided, uncond image"}


def shares_table(run: Run) -> list[str]:
    lines = [
        "| setting | branch | target share [95% CI] | chance | target - chance [95% CI] | distractor - chance "
        "[95% CI] | top distractor share [95% CI] | target above every distractor % [95% CI] (no preference) | "
        "camera's part of all attention | scenes |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for setting, scenes in run.scenes.items():
        n_d = len(scenes[0]["distractor_names"])
        for branch in ("plain", "cond", "uncond"):
            target, top = scene_values(scenes, branch), scene_values(scenes, branch, "top_distractor")
            t_ex, d_ex = excesses(scenes, branch)
            above = sum(s[branch]["all"]["target_above_distractors"] for s in scenes)
            lo, hi = wilson(above, len(scenes))
            mass = np.mean([s[branch]["key_mass"][run.config["camera"]] for s in scenes])
            lines.append(
                f"| {setting} | {BRANCH_LABELS[branch]} | {fmt_ci(*bootstrap_mean(target))} | "
                f"{chance_shares(scenes).mean():.3f} | {fmt_ci(*bootstrap_mean(t_ex))} | "
                f"{fmt_ci(*bootstrap_mean(d_ex))} | "
                f"{fmt_ci(*bootstrap_mean(top))} | {100 * above / len(scenes):.0f} [{100 * lo:.0f}, {100 * hi:.0f}] "
                f"({100 / (n_d + 1):.0f}) | {mass:.3f} | {len(scenes)} |"
            )
    return lines


def layers_table(run: Run) -> list[str]:
    """Per expert layer: the plain chunk's excess attention on the target and on a distractor, their
    difference (is it the target, or any block?), and the real image against the uncond image."""
    lines = [
        "| setting | expert layer | target - chance [95% CI] | distractor - chance [95% CI] | target excess - "
        "distractor excess [95% CI] | Wilcoxon p | target share, cond - uncond [95% CI] |",
        "|---|---|---|---|---|---|---|",
    ]
    for setting, scenes in run.scenes.items():
        layers = len(scenes[0]["plain"]["map_per_layer"])
        for layer in [*range(layers), None]:
            t_ex, d_ex = excesses(scenes, "plain", layer)
            spec = paired_difference(t_ex, d_ex)
            cond, uncond = excesses(scenes, "cond", layer)[0], excesses(scenes, "uncond", layer)[0]
            cu = paired_difference(cond, uncond)  # the chance term cancels
            lines.append(
                f"| {setting} | {'all' if layer is None else layer} | {fmt_ci(*bootstrap_mean(t_ex))} | "
                f"{fmt_ci(*bootstrap_mean(d_ex))} | {fmt_ci(spec.mean, spec.low, spec.high)} | "
                f"{fmt_p(spec.p)} | {fmt_ci(cu.mean, cu.low, cu.high)} |"
            )
    return lines


def differences_table(run: Run) -> list[str]:
    w = run.config["guidance_scale"]
    pairs = [
        ("cond", "plain", f"guided cond - plain (what w = {w:g} does to the cond branch's attention)"),
        ("cond", "uncond", "cond - uncond (real image against uncond image, same guided chunk)"),
    ]
    lines = [
        "| setting | difference of the target share | mean [95% CI] | Wilcoxon p | scenes |",
        "|---|---|---|---|---|",
    ]
    for setting, scenes in run.scenes.items():
        for a, b, label in pairs:
            d = paired_difference(scene_values(scenes, a), scene_values(scenes, b))
            lines.append(f"| {setting} | {label} | {fmt_ci(d.mean, d.low, d.high, 4)} | {fmt_p(d.p)} | {d.n} |")
    return lines


def outcome_rows(run: Run) -> list[tuple[str, str, str, str, object, int]]:
    """(setting, cell, branch, metric, Groups or None, matched scenes) for each cell with episodes."""
    rows = []
    for setting, scenes in run.scenes.items():
        for cell, branch in (("w1", "plain"), (run.guided_cell, "cond")):
            episodes = run.cells.get(setting, {}).get(cell)
            if not episodes:
                continue
            matched = [(s, episodes[s["episode_seed"]]) for s in scenes if s["episode_seed"] in episodes]
            ok = np.array([e["is_success"] for _, e in matched], dtype=bool)
            ms = [s for s, _ in matched]
            metrics = (
                ("target share", scene_values(ms, branch)),
                ("target - top distractor", target_margin(ms, branch)),
            )
            for metric, v in metrics:
                rows.append((setting, cell, branch, metric, compare_groups(v[ok], v[~ok]), len(matched)))
    return rows


def layer_outcome_table(run: Run) -> list[str]:
    """Exploratory: the plain target share of each expert layer against the w = 1 episode's success."""
    lines = [
        "| setting | expert layer | success / failure | AUC of the target share [95% CI] | Mann-Whitney p |",
        "|---|---|---|---|---|",
    ]
    for setting, scenes in run.scenes.items():
        episodes = run.cells.get(setting, {}).get("w1")
        if not episodes:
            continue
        matched = [(s, episodes[s["episode_seed"]]["is_success"]) for s in scenes if s["episode_seed"] in episodes]
        ok = np.array([o for _, o in matched], dtype=bool)
        for layer in range(len(scenes[0]["plain"]["map_per_layer"])):
            share = np.array([excess(s, "plain", layer)[0] + s["chance"]["target"] for s, _ in matched])
            g = compare_groups(share[ok], share[~ok])
            if g is not None:
                lines.append(
                    f"| {setting} | {layer} | {g.n_yes} / {g.n_no} | {fmt_ci(g.auc, g.auc_low, g.auc_high)} "
                    f"| {fmt_p(g.p)} |"
                )
    return lines


def outcome_table(rows) -> list[str]:
    lines = [
        "| setting | cell (share of) | value | episodes success / failure | mean in successes | "
        "mean in failures | difference [95% CI] | AUC [95% CI] | Mann-Whitney p |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for setting, cell, branch, metric, g, n in rows:
        if g is None:
            lines.append(f"| {setting} | {cell} ({branch}) | {metric} | {n} matched, one outcome only | | | | | |")
            continue
        lines.append(
            f"| {setting} | {cell} ({branch}) | {metric} | {g.n_yes} / {g.n_no} | {g.mean_yes:.3f} | "
            f"{g.mean_no:.3f} | {fmt_ci(g.diff, g.diff_low, g.diff_high)} | "
            f"{fmt_ci(g.auc, g.auc_low, g.auc_high)} | {fmt_p(g.p)} |"
        )
    return lines


def outcome_verdict(rows) -> str:
    tested = [(s, c, m, g) for s, c, _, m, g, _ in rows if g is not None]
    if not tested:
        return (
            "No cell of this run records per-episode outcomes for these seeds, so the share is not joined with success."
        )
    clear = [(s, c, m, g) for s, c, m, g in tested if g.auc_low > 0.5 or g.auc_high < 0.5]
    if not clear:
        return (
            f"None of the {len(tested)} comparisons separates successful from failed episodes: every AUC interval "
            "contains 0.5."
        )
    found = "; ".join(
        f"`{s}` {c}, {m}: higher in {'successes' if g.auc > 0.5 else 'failures'} (AUC {g.auc:.3f} "
        f"[{g.auc_low:.3f}, {g.auc_high:.3f}])"
        for s, c, m, g in clear
    )
    return (
        f"{len(clear)} of {len(tested)} comparisons have an AUC interval that excludes 0.5 (uncorrected for the "
        f"{len(tested)} comparisons): {found}; the others contain it."
    )


COMPARE = {"above": "larger than", "below": "smaller than", "indistinguishable from": "indistinguishable from"}


def chance_verdict(run: Run) -> str:
    """What the plain chunk's attention does with the target, in words computed from the intervals."""

    def where(mean: float, low: float, high: float) -> str:
        return "above" if low > 0 else ("below" if high < 0 else "indistinguishable from")

    parts = []
    for setting, scenes in run.scenes.items():
        t_ex, d_ex = excesses(scenes, "plain")
        spec = paired_difference(t_ex, d_ex)
        layers = len(scenes[0]["plain"]["map_per_layer"])
        per_layer = [paired_difference(*excesses(scenes, "plain", i)) for i in range(layers)]
        specific = [str(i) for i, d in enumerate(per_layer) if d.low > 0]
        against = [str(i) for i, d in enumerate(per_layer) if d.high < 0]
        parts.append(
            f"`{setting}`: over all layers the target share is {where(*bootstrap_mean(t_ex))} chance, and the "
            f"target's excess over chance is {COMPARE[where(spec.mean, spec.low, spec.high)]} a distractor's"
            + (
                f"; it exceeds a distractor's in layer{'s' if len(specific) > 1 else ''} {', '.join(specific)}"
                if specific
                else "; in no single layer does it exceed a distractor's"
            )
            + (
                f" and falls short of it in layer{'s' if len(against) > 1 else ''} {', '.join(against)}"
                if against
                else ""
            )
        )
    return "At w = 1, " + ". ".join(parts) + "."


# --- figures ---------------------------------------------------------------------------------------
def example_rows(run: Run) -> list[tuple[dict, dict]]:
    """Per setting, the first scene whose w = 1 episode succeeded and the first that failed (else the first two)."""
    rows = []
    for setting, scenes in run.scenes.items():
        episodes = run.cells.get(setting, {}).get("w1", {})
        picked = []
        for want in (True, False):
            hit = next((s for s in scenes if episodes.get(s["episode_seed"], {}).get("is_success") is want), None)
            if hit is not None:
                picked.append(
                    (
                        hit,
                        "success"
                        if want
                        else ("wrong object" if episodes[hit["episode_seed"]]["wrong_object"] else "failure"),
                    )
                )
        if not picked:
            picked = [(s, "") for s in scenes[:2]]
        for scene, outcome in picked:
            label = f"{setting} {scene['reset_seed']}" + (f": {outcome} at w = 1" if outcome else "")
            rows.append(({**scene, "label": label}, load_images(run.path / setting / f"seed{scene['reset_seed']}.npz")))
    return rows


def plot_profiles(run: Run, path: Path) -> Path:
    """The target share per expert layer (all steps) and per Euler step (all layers), per setting."""
    from .figure import _plt

    plt = _plt()
    settings = list(run.scenes)
    fig, axes = plt.subplots(2, len(settings), figsize=(4.2 * len(settings), 5.6), squeeze=False)
    for col, setting in enumerate(settings):
        scenes = run.scenes[setting]
        views = (("per_layer", "expert layer"), ("per_step", "Euler step (t from 1 to 0)"))
        for row, (view, xlabel) in enumerate(views):
            ax = axes[row][col]
            for branch, color in (("plain", "tab:blue"), ("cond", "tab:orange"), ("uncond", "tab:gray")):
                per = np.array([s[branch][view] for s in scenes])
                x = np.arange(per.shape[1])
                cis = np.array([bootstrap_mean(per[:, i])[1:] for i in x])
                ax.plot(x, per.mean(axis=0), "o-", color=color, label=BRANCH_LABELS[branch], ms=3)
                ax.fill_between(x, cis[:, 0], cis[:, 1], color=color, alpha=0.2)
            ax.axhline(chance_shares(scenes).mean(), color="k", ls=":", lw=1, label="chance (target's patch fraction)")
            ax.set_xticks(x)
            ax.set_xlabel(xlabel)
            ax.set_ylabel("target attention share")
            ax.set_title(f"{setting} ({len(scenes)} scenes)", fontsize=9)
    axes[0][0].legend(fontsize=7)
    save_figure(fig, path, dpi=130)
    return path


# --- the page --------------------------------------------------------------------------------------
def provenance_lines(run: Run) -> list[str]:
    c = run.config
    soft = ", ".join(f"{k} {v}" for k, v in c["software"].items() if v)
    git = c["git"]
    seeds = sorted({s["reset_seed"] for scenes in run.scenes.values() for s in scenes})
    return [
        f"- run folder `{run.path}`: {c['policy_type']} `{c['policy_path']}`, model.safetensors sha256 "
        f"`{c['policy_sha256']}`, train_config.json sha256 `{c['train_config_sha256']}`"
        + (
            f" (experiment run `{run.experiment_run}`, found by that sha256 in its cells' provenance)"
            if run.experiment_run and not c.get("experiment_run")
            else ""
        ),
        f"- settings {', '.join(f'`{s}` ({len(v)} scenes)' for s, v in run.scenes.items())}; reset seeds "
        f"{seeds[0]}-{seeds[-1]}; camera `{c['camera']}`, image {c['image_size']} px, guidance {c['guidance_scale']:g} "
        f"with `{c['uncond_mode']}`, {c['num_inference_steps']} Euler steps, noise seed {c['noise_seed']} + reset "
        f"seed, patch_min_fraction {c['patch_min_fraction']:g}",
        f"- software: {soft}; torch threads: {c['torch_threads']}, {c['machine']}; git commit "
        f"`{git['commit']}`, {_package_state(git)}",
        f"- command: `lerobot-tag-attention --policy_path={c['policy_path']} --settings='[{','.join(c['settings'])}]'"
        f" --first_seed={c['first_seed']} --num_scenes={c['num_scenes']}"
        + "".join(f" --{k}={c[k]}" for k in ("torch_threads",) if c.get(k) is not None)
        + f" --output_dir={c['output_dir']}`",
    ]


def _package_state(git: dict) -> str:
    if git.get("package_dirty") is None:
        return "package state unrecorded"
    package = "lerobot_tag differed from it" if git["package_dirty"] else "lerobot_tag as committed"
    others = " (other tracked files had uncommitted changes)" if git["dirty"] and not git["package_dirty"] else ""
    return package + others


def render(runs: list[Run], images: dict[str, str], command: str) -> str:
    run = runs[0]
    c = run.config
    rows = outcome_rows(run)
    lines = [
        "# Where the action tokens look: the target attention share",
        "",
        f"Generated by `{command}` from `lerobot-tag-attention` run folders; do not edit by hand.",
        "",
        "**Exploratory.** Nothing on this page is a primary claim (those and their verdicts open the results pages, "
        "docs/results*.md); each p-value has its Benjamini-Hochberg q-value over this page beside it.",
        "",
        "**What is measured.** For the first observation of an evaluation episode (same env, setting and seed as the "
        "experiment's cells), the first action chunk is sampled twice with the same noise: plain (w = 1) and guided "
        f"(w = {c['guidance_scale']:g}, uncond `{c['uncond_mode']}`). Forward hooks on the action expert's attention "
        "modules record, at every Euler step and layer, the attention of the action tokens (mean over heads and over "
        f"the chunk's action tokens) on the `{c['camera']}` camera's image patches (the hooks leave the chunk "
        "bit-identical). The **target share** is the part of that camera attention that falls on patches the "
        f"target covers (the env's exact `{c['camera']}_target_mask`; a patch counts when more than "
        f"{c['patch_min_fraction']:g} of its pixels are target, i.e. any pixel: a block is ~25 px of a 64 px image, "
        "a patch 256 px), averaged over all Euler steps and layers (the chunk integrates every step; step 0 and "
        "per-layer values are in the JSON). **Chance** is the target's fraction of patches (the share of uniform "
        "attention). The distractors' shares use their MuJoCo segmentation masks; the top distractor is the one "
        "with the largest share. The uncond branch's target share is attention on the patches where the target "
        "would be, in an image that does not show it.",
        "",
        f"## Checkpoint `{run.name}`",
        "",
        *shares_table(run),
        "",
        "**Distractor - chance** is the mean over distractors of each one's share minus its own patch fraction, "
        "so it compares with target - chance whatever the blocks' sizes; (no preference) is 1 / (distractors + 1), "
        "the rate of the target being attended most if it were one block like the others.",
        "",
        chance_verdict(run),
        "",
        *differences_table(run),
        "",
        "Per expert layer (averaged over the Euler steps), the plain chunk: is the excess attention on the target "
        "more than on any block (target excess - distractor excess), and does the real image draw more onto the "
        "target's patches than the uncond image (cond - uncond, in the guided chunk)?",
        "",
        *layers_table(run),
        "",
        "### Does the share predict success?",
        "",
        "Each scene is joined with the episode of the same seed in the experiment's cell "
        f"(`{DEFAULT_RESULTS}/{run.experiment_run}/<setting>/<cell>.json`): the plain share with `w1`, the guided cond "
        f"share with `{run.guided_cell}`. The episode used its own noise draw, the share here one fixed draw; at the "
        "first observation both start from the same scene and state.",
        "",
        *outcome_table(rows),
        "",
        outcome_verdict(rows),
        "",
        "Exploratory, per expert layer (layer 1 is where the target draws more attention than a distractor, above): "
        "the plain target share against the `w1` episode's success, one more comparison per layer.",
        "",
        *layer_outcome_table(run),
        "",
    ]
    if "scenes" in images:
        lines += [
            f"![attention examples]({images['scenes']})",
            "",
            "Per setting, the first scene whose w = 1 episode succeeded and the first that failed: the camera "
            "(target outlined green, distractors dashed white), the uncond image, and the action tokens' "
            "attention over the camera's patches (one colour scale per row) at w = 1 and in the guided chunk's "
            "two branches.",
            "",
        ]
    if "profiles" in images:
        lines += [
            f"![target share per layer and step]({images['profiles']})",
            "",
            "Target share per expert layer (averaged over the Euler steps) and per Euler step (averaged over "
            "the layers): mean over scenes with its 95% bootstrap band; dotted: chance.",
            "",
        ]
    lines += ["## Against the baseline (prob 0): does training with the swap raise the target share?", ""]
    pairs = recipe_pairs(runs)
    if pairs:
        lines += recipe_section(pairs)
    else:
        lines += [
            "No training seed has an attention run of both recipes yet. The experiment's `attention` stage "
            "measures every run that has a checkpoint (`lerobot-tag-experiment --config_path=experiments/"
            "tag_clutter_10k/config.yaml --stages='[attention,report]'`).",
            "",
        ]
    if len(runs) > 1:
        rows = outcomes(runs)
        lines += [
            "### Every run",
            "",
            *runs_table(rows),
            "",
            runs_verdict(rows),
            "",
            "A run without cells of its checkpoint (a retrained run's folder, `_retrain`, whose cells came from "
            "another checkpoint) is not joined with success.",
            "",
        ]
    lines += [
        "## Running it",
        "",
        "```bash",
        "# per-scene JSON (+ images .npz, a figure for the first scene of each setting), resumable, one tqdm bar",
        "lerobot-tag-attention --policy_path=checkpoints/tag_pi0_tiny_reach --settings='[d6,near]' --num_scenes=100 \\",
        "  --torch_threads=1 --output_dir=experiments/tag_clutter_10k/attention/prob0.1_seed1",
        "# this page and its figures (--docs: docs/attention.md, docs/images/; else report/ in the first folder)",
        f"{command}",
        "# or both steps for every run of the experiment that has a checkpoint (its config's attention_dir)",
        "lerobot-tag-experiment --config_path=experiments/tag_clutter_10k/config.yaml --stages='[attention,report]'",
        "```",
        "",
        "Flags: `--settings` (experiment setting names: `d6`, `near`, `lookalike+d6`, `nominal`, ...), `--first_seed` "
        "and `--num_scenes` or `--seeds`, `--guidance_scale`, `--uncond_mode`, `--camera`, `--image_size`, "
        "`--noise_seed`, `--patch_min_fraction` (0: any pixel), `--num_figures`, `--experiment_run`, `--batch_size` "
        "(scenes per policy call), `--torch_threads`, `--device`. "
        "In Python: `lerobot_tag.attention.capture_chunk(policy, batch)` returns the chunk and an `ActionAttention` "
        "(cond and uncond weights, steps x layers x batch x action tokens x keys); "
        "`lerobot_tag.attention.object_shares` turns a patch map and masks into shares.",
        "",
        "Caveat: attention on a patch's key at an expert layer is attention on that position's state in the "
        "PaliGemma prefix at the same layer, which has mixed with the other prefix tokens (images and prompt "
        "attend to each other bidirectionally); a share is where the action tokens read, not a pixel attribution.",
        "",
    ]
    lines += ["## Provenance", ""]
    for r in runs:
        lines += provenance_lines(r)
    lines += [
        "",
        "## Other policy types",
        "",
        "tag_pi05 uses the same capture: its expert is the same Gemma stack over the PaliGemma prefix, and the "
        "action tokens are the suffix's last `chunk_size` queries (pi05's suffix has no state token). "
        "tag_smolvla has a layout of its own (`lerobot_tag/policies/tag_smolvla/attention.py`): its expert "
        "computes attention in `SmolVLMWithExpertModel.eager_attention_forward`, which returns no probabilities, so "
        "while a chunk is sampled a wrapper of that method calls it unchanged (the chunk stays bit-identical) and, "
        "inside each denoising step, recomputes the softmax from the same query, key and mask, checks that it "
        "reproduces LeRobot's output and records it. Its cross-attention layers (every other one, by default) "
        "attend to the projected prefix only, so their rows put no weight on the suffix; a camera's keys are its "
        "connector tokens (after two image markers with `add_image_special_tokens`), and the prefix ends with the "
        "language and a state token.",
        "",
    ]
    return "\n".join(lines)


def write_report(run_dirs: list[Path], output: Path, images_dir: Path, results_dir: Path, command: str) -> str:
    runs = [load_run(Path(d), results_dir) for d in run_dirs]
    if not runs[0].scenes:
        raise SystemExit(f"{run_dirs[0]} holds no finished scenes; run lerobot-tag-attention first.")
    from .figure import scenes_figure

    images = {}
    scenes_path = scenes_figure(
        example_rows(runs[0]), images_dir / "attention_scenes.png", uncond_label=runs[0].config["uncond_mode"]
    )
    profiles_path = plot_profiles(runs[0], images_dir / "attention_profiles.png")
    for key, p in (("scenes", scenes_path), ("profiles", profiles_path)):
        images[key] = Path(os.path.relpath(p, output.parent)).as_posix()
    with collecting() as family:  # every p-value of the page is exploratory: its q-value over the page beside it
        text = family.finish(render(runs, images, command))
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(text)
    return text


def default_paths(first_run: Path) -> tuple[Path, Path]:
    """Where the page and its figures go without ``--docs``, ``--output`` or ``--images``: beside the run."""
    folder = Path(first_run) / REPORT_DIR
    return folder / "attention.md", folder / "images"


def report_command(run_dirs: list[Path], output: Path, images: Path, results_dir: Path) -> str:
    """The command that writes this page to ``output`` and its figures to ``images`` (the page prints it)."""
    parts = ["python -m lerobot_tag.attention.report", *(str(d) for d in run_dirs)]
    if (Path(output), Path(images)) == (DOCS_PAGE, DOCS_IMAGES):
        parts.append("--docs")
    elif (Path(output), Path(images)) != default_paths(run_dirs[0]):
        parts += [f"--output {output}", f"--images {images}"]
    if Path(results_dir) != Path(DEFAULT_RESULTS):
        parts.append(f"--results {results_dir}")
    return " ".join(parts)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument(
        "run_dirs",
        nargs="*",
        default=[DEFAULT_RUN],
        help="lerobot-tag-attention output folders; the first is the run the page details, every folder enters the "
        f"recipe comparison (default: {DEFAULT_RUN})",
    )
    p.add_argument(
        "--docs",
        action="store_true",
        help=f"write the project's page, {DOCS_PAGE}, and its figures in {DOCS_IMAGES}/ (run from the repository's "
        "root), replacing the committed ones",
    )
    p.add_argument("--output", help=f"the page (default: <first run_dir>/{REPORT_DIR}/attention.md)")
    p.add_argument("--images", help=f"the figures' folder (default: <first run_dir>/{REPORT_DIR}/images)")
    p.add_argument(
        "--results",
        default=DEFAULT_RESULTS,
        help="the experiment's results folder (cell JSONs) (default: %(default)s)",
    )
    args = p.parse_args(argv)
    if args.docs and (args.output or args.images):
        p.error("--docs writes docs/attention.md and docs/images; give either it or --output / --images")
    dirs = [Path(d) for d in args.run_dirs]
    output, images = (DOCS_PAGE, DOCS_IMAGES) if args.docs else default_paths(dirs[0])
    output, images = Path(args.output or output), Path(args.images or images)
    command = report_command(dirs, output, images, Path(args.results))
    write_report(dirs, output, images, Path(args.results), command)
    print(f"wrote {output} and its figures in {images}")


if __name__ == "__main__":
    main()
