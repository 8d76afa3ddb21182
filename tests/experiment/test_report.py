import json
import math

import numpy as np
import pytest

from lerobot_tag.experiment.cells import Paired, load_cells, paired, pool
from lerobot_tag.experiment.report import render, stats_context, write_report
from lerobot_tag.reporting.stats import wilson


def test_wilson_matches_known_values_and_stays_in_bounds():
    lo, hi = wilson(50, 100)
    assert lo == pytest.approx(0.4038, abs=1e-3) and hi == pytest.approx(0.5962, abs=1e-3)
    # 7/20 at 95%: 0.1812-0.5671, the score interval without continuity correction (Newcombe 1998, method 3)
    assert wilson(7, 20) == pytest.approx((0.181192, 0.567146), abs=1e-6)
    assert wilson(7, 20, confidence=0.99) == pytest.approx((0.146393, 0.628338), abs=1e-6)  # the closed form, z 2.5758
    assert wilson(0, 100)[0] == 0.0 and 0.03 < wilson(0, 100)[1] < 0.04  # not a zero-width interval
    assert wilson(100, 100)[1] == 1.0
    with pytest.raises(ValueError):
        wilson(0, 0)


def _cell(tmp, prob, seed, setting, scale, mode, success_rate, n=40, wrong_rate=0.0, first=0, provenance=None):
    """Episodes ``first`` .. ``first + rate * n`` succeed (so cells can succeed on different scenes);
    without ``provenance`` the cell is one from before it was recorded."""
    k_s, k_w = round(success_rate * n), round(wrong_rate * n)
    succ = (np.arange(n) >= first) & (np.arange(n) < first + k_s)
    wrong = ~succ & (np.arange(n) >= first + k_s) & (np.arange(n) < first + k_s + k_w)
    episodes = [
        {
            "episode_seed": i,
            "instruction": "go to the red block",
            "steps": 20,
            "is_success": bool(s),
            "wrong_object": bool(w),
            "near_miss": False,
            "process_score": 1.0 if s else 0.5,
        }
        for i, (s, w) in enumerate(zip(succ, wrong, strict=True))
    ]
    run = f"prob{prob:g}_seed{seed}"
    name = "w1" if scale == 1 else f"w{scale:g}_{mode}"
    path = tmp / run / setting / f"{name}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(
        json.dumps(
            {
                "run": run,
                "counterfactual_prob": prob,
                "train_seed": seed,
                "setting": {"name": setting},
                "guidance_scale": scale,
                "uncond_mode": mode,
                "n_episodes": n,
                "episodes": episodes,
                **({"provenance": provenance} if provenance else {}),
            }
        )
    )


@pytest.fixture
def results(tmp_path):
    curve = {1.0: 0.5, 1.25: 0.7, 1.5: 0.65, 2.0: 0.6, 8.0: 0.2}
    for seed in (1, 2):
        for scale, rate in curve.items():
            for mode in ("background", "erase"):
                _cell(
                    tmp_path,
                    0.1,
                    seed,
                    "nominal",
                    scale,
                    mode,
                    rate - (0.1 if mode == "erase" and scale > 1 else 0),
                    wrong_rate=0.1,
                )
                if scale == 1.0:
                    break
        _cell(tmp_path, 0.0, seed, "nominal", 1.0, None, 0.45, wrong_rate=0.3)
        _cell(tmp_path, 0.1, seed, "d6", 1.0, None, 0.3)
        _cell(tmp_path, 0.1, seed, "d6", 1.25, "background", 0.4)
        _cell(tmp_path, 0.0, seed, "d6", 1.0, None, 0.25)
    _cell(tmp_path, 0.1, 3, "d6", 1.0, None, 1.0)  # seed 3 has no guided d6 cell yet
    return tmp_path


def test_pool_sums_episodes_over_seeds(results):
    stats = {(s.setting, s.prob, s.scale, s.mode): s for s in pool(load_cells(results))}
    peak = stats[("nominal", 0.1, 1.25, "background")]
    assert peak.n == 80 and peak.seeds == (1, 2)
    assert peak.counts["is_success"] == 56 and peak.rate("is_success") == pytest.approx(0.7)
    assert peak.interval("is_success") == wilson(56, 80)
    assert peak.process_mean == pytest.approx(0.85)
    assert math.isclose(stats[("nominal", 0.0, 1.0, None)].rate("is_success"), 0.45)


def test_report_states_what_the_numbers_show(results, tmp_path):
    docs, images = tmp_path / "docs" / "results.md", tmp_path / "docs" / "images"
    text = write_report(results, docs, images)
    assert docs.read_text() == text
    assert (images / "results_guidance_scale.png").stat().st_size > 1000
    assert (images / "results_settings.png").stat().st_size > 1000
    assert "![success vs guidance scale](images/results_guidance_scale.png)" in text  # relative to the page
    assert f"report {results} {docs} {images}`" in text  # the page names the arguments that rebuild it
    assert "| tag_pi0 (counterfactual_prob 0.1), w = 1.25, background | 70.0 [59, 79]" in text
    assert (
        "Training runs in these results: tag_pi0 (counterfactual_prob 0.1): seeds [1, 2]; "
        "baseline (plain pi0 training, prob 0): seeds [1, 2]."
    ) in text
    assert "background: success peaks at w = 1.25 (70.0%" in text
    assert "at w = 8 it is 20.0% (falls off; the CIs are apart)" in text
    assert (
        "Static against real-time uncond images: best static w = 1.25, background 70.0% vs best "
        "real-time w = 1.25, erase 60.0% (static higher, but the CIs overlap: no clear difference; "
        "paper: static better)"
    ) in text
    assert (
        "- Training with the swap, unguided (the paper trains every model with it, so it makes no claim "
        "here): success baseline 45.0% [35, 56], tag_pi0 50.0% [39, 61]: +5.0 points (the CIs overlap)."
    ) in text
    assert (
        "Wrong-object executions: baseline 30.0% [21, 41]; tag_pi0 unguided 10.0% [5, 19] (training with the "
        "swap: -20.0 points (the CIs are apart)); at its most successful guided cell (w = 1.25, background) "
        "10.0% [5, 19] (guidance: +0.0 points (the CIs overlap)). Paper: TAG reduces them."
    ) in text
    # a seed evaluated on only part of a setting's cells stays out of every d6 number, and is named
    assert (
        "Left out until their seed has every cell of the setting (1 of the saved cells): prob0.1_seed3 on d6." in text
    )
    # per-setting row: baseline, tag w=1, tag w=1.25 background (erase is not the suite mode)
    assert "| `d6` | 25.0 [17, 35] / 0 | 30.0 [21, 41] / 0 | 40.0 [30, 51] / 0 | — |" in text
    assert (
        "Baseline sweep, settings by the baseline's wrong-object rate at w = 1 (2 seed(s), 80 episodes "
        "each): `nominal` 30% (success 45%); `d6` 0% (success 25%)."
    ) in text
    # each setting is described, and the training one is marked
    assert (
        "| `nominal` | reach: 3 distractors in distinct colours; the target is red, green, blue, yellow "
        "(the training distribution) |"
    ) in text
    assert "| `d6` | reach: 6 distractors in distinct colours; the target is red, green, blue, yellow |" in text


def test_report_says_when_guidance_does_not_help(tmp_path):
    for seed in (1,):
        _cell(tmp_path, 0.1, seed, "nominal", 1.0, None, 0.8)
        for scale in (1.25, 2.0, 8.0):
            _cell(tmp_path, 0.1, seed, "nominal", scale, "black", 0.8 - 0.1 * scale)
            _cell(tmp_path, 0.1, seed, "nominal", scale, "erase", 0.85 if scale == 2.0 else 0.8)
    stats = pool(load_cells(tmp_path))
    text = render(stats_context(stats))
    assert "black: success peaks at w = 1 (80.0%" in text
    assert "at w = 8 it is 0.0% (falls off; the CIs are apart)" in text
    # a drop within the intervals is not called a fall-off
    assert (
        "erase: success peaks at w = 2 (85.0%, CI 71-93; paper: about 1.25); against unguided, the CIs "
        "overlap; at w = 8 it is 80.0% (below the peak, but the CIs overlap: no clear fall-off)."
    ) in text
    assert (
        "Static against real-time uncond images: best static w = 1.25, black 67.5% vs best real-time w = 2, "
        "erase 85.0% (static lower, but the CIs overlap: no clear difference"
    ) in text
    assert "baseline (prob 0): none yet" in text
    only_two = render(stats_context(pool([c for c in load_cells(tmp_path) if c["guidance_scale"] in (1.0, 1.25)])))
    assert "black: success peaks" not in only_two  # a curve needs two guided scales
    assert "Wrong-object executions: tag_pi0 unguided 0.0% [0, 9]; at its most successful guided" in only_two
    only_unguided = pool([c for c in load_cells(tmp_path) if c["guidance_scale"] == 1.0])
    assert "Not enough cells yet to compare" in render(stats_context(only_unguided))  # no empty headings


def test_static_against_realtime_says_apart_and_tied(tmp_path):
    _cell(tmp_path, 0.1, 1, "d6", 1.0, None, 0.5)
    for scale, (static, realtime) in {1.25: (0.9, 0.3), 2.0: (0.5, 0.5)}.items():
        _cell(tmp_path, 0.1, 1, "d6", scale, "background", static)
        _cell(tmp_path, 0.1, 1, "d6", scale, "gray_mask", realtime)
    text = render(stats_context(pool(load_cells(tmp_path))))
    assert (
        "best static w = 1.25, background 90.0% vs best real-time w = 2, gray_mask 50.0% (static higher; the "
        "CIs are apart; paper: static better)"
    ) in text
    tied = render(stats_context(pool([c for c in load_cells(tmp_path) if c["guidance_scale"] != 1.25])))
    assert "vs best real-time w = 2, gray_mask 50.0% (tied; paper: static better)" in tied


def test_report_without_results_names_the_fix(tmp_path):
    with pytest.raises(FileNotFoundError, match="lerobot-tag-experiment --stages='\\[eval\\]'"):
        write_report(tmp_path, tmp_path / "r.md", tmp_path)


def test_scale_plot_adds_a_row_per_seed_only_when_a_curve_pools_seeds(tmp_path):
    from PIL import Image

    from lerobot_tag.experiment.report import plot_scale_curves

    heights = {}
    for seeds in ((1,), (1, 2)):
        root = tmp_path / f"seeds{len(seeds)}"
        for seed in seeds:
            for scale in (1.0, 1.25, 2.0, 8.0):
                _cell(root, 0.1, seed, "d6", scale, "background", 0.8 if seed == 1 else 0.1)
        path = root / "curve.png"
        assert plot_scale_curves(pool(load_cells(root)), path)
        heights[len(seeds)] = Image.open(path).size[1]
    assert heights[2] > 1.8 * heights[1]  # pooled curves on top, each seed's below


def test_report_flags_arms_that_pool_different_training_seeds(tmp_path):
    for seed in (1, 2):
        for setting in ("nominal", "camera"):
            _cell(tmp_path, 0.0, seed, setting, 1.0, None, 0.3)
        for scale in (1.0, 1.25):
            _cell(tmp_path, 0.1, seed, "nominal", scale, "background", 0.5)
    for scale in (1.0, 1.25):  # tag_pi0 seed 2 not yet evaluated on camera
        _cell(tmp_path, 0.1, 1, "camera", scale, "background", 0.9)
    text = write_report(tmp_path, tmp_path / "docs" / "results.md", tmp_path / "docs" / "images")
    assert "| `camera` | 30.0 [21, 41] / 0 | 90.0 [77, 96] / 0 | 90.0 [77, 96] / 0 | 1, 2 / 1 |" in text
    assert "| `nominal` | 30.0 [21, 41] / 0 | 50.0 [39, 61] / 0 | 50.0 [39, 61] / 0 | 1, 2 / 1, 2 |" in text
    swap_lines = [line for line in text.splitlines() if line.startswith("- Training with the swap")]
    assert len(swap_lines) == 2
    assert "unmatched" not in swap_lines[0]  # nominal
    assert swap_lines[1].endswith("; unmatched training seeds: baseline [1, 2], tag_pi0 [1].")  # camera


def test_sign_test_is_exact_and_two_sided():
    assert Paired(8, 0, 40).p_value == pytest.approx(2 / 2**8, rel=1e-12)
    assert Paired(1, 9, 40).p_value == pytest.approx(2 * (1 + 10) / 2**10, rel=1e-12)
    assert Paired(9, 1, 40).p_value == Paired(1, 9, 40).p_value
    assert Paired(5, 5, 40).p_value == 1.0 and Paired(0, 0, 40).p_value == 1.0
    assert Paired(3, 1, 40) + Paired(5, 0, 60) == Paired(8, 1, 100)


def test_paired_compares_cells_scene_by_scene(tmp_path):
    # same success rate, different scenes: the pooled rates agree, the scenes do not
    _cell(tmp_path, 0.1, 1, "d6", 1.0, None, 0.5)
    _cell(tmp_path, 0.1, 1, "d6", 1.25, "background", 0.5, first=10)
    _cell(tmp_path, 0.1, 2, "d6", 1.0, None, 0.5)  # seed 2 has no guided cell: no pairs from it
    before, after = pool(load_cells(tmp_path))
    assert before.rate("is_success") == after.rate("is_success") == 0.5
    assert paired(before, after, "is_success") == Paired(gained=10, lost=10, pairs=40)
    assert paired(after, before, "is_success") == Paired(gained=10, lost=10, pairs=40)


def test_summary_counts_settings_and_scenes(results, tmp_path):
    text = write_report(results, tmp_path / "docs" / "results.md", tmp_path / "docs" / "images")
    summary = text[text.index("## Summary") : text.index("## How these numbers")]
    # nominal: 50% -> 70% with guidance for each of 2 seeds, on 40 shared scenes each (8 gained, 0 lost);
    # the 10% wrong-object episodes follow the successes, so 4 scenes turn wrong and 4 stop being wrong
    assert (
        "| `nominal` | +20.0; scenes 16 up, 0 down; per seed +20, +20 | +0.0; scenes 8 up, 8 down | "
        "+5.0; per seed +5, +5 | -20.0 (apart) |"
    ) in summary
    # d6: 30% -> 40% (4 gained per seed); seed 3 (unguided only) is left out before pooling
    assert "| `d6` | +10.0; scenes 8 up, 0 down; per seed +10, +10 |" in summary
    assert (
        "Scene by scene, a success with guidance only in 24 scenes, without only in 0, of 160 over 2 "
        f"settings: exact sign test p = {2 / 2**24:.2g} (q "
    ) in summary
    assert "success higher with the CIs apart in 0 of 2 settings, the other way in 0" in summary
    assert "wrong object lower with the CIs apart in 1 of 2 settings" in summary  # the swap on nominal
    assert "peaks at w = `nominal` background 1.25; `nominal` erase 1.25" in summary
    assert "static higher in 1, tied in 0, lower in 0 of 1 sweeps; the CIs apart in 0." in summary


def test_grounding_table_names_the_runs_that_do_not_read_their_instruction(results):
    from lerobot_tag.experiment.grounding import grounding_section

    assert "Not measured yet" in "\n".join(grounding_section(results, "lerobot-tag-experiment"))
    for seed, change in ((1, 2.9), (2, 0.4)):
        (results / f"prob0.1_seed{seed}" / "sensitivity.json").write_text(
            json.dumps(
                {
                    "run": f"prob0.1_seed{seed}",
                    "policy_type": "tag_pi0",
                    "counterfactual_prob": 0.1,
                    "train_seed": seed,
                    "chunk_norm": 3.8,
                    "instruction_change": change,
                    "grounds": change >= 0.3 * 3.8,
                    "provenance": {"checkpoint": {"sha256": f"{seed}" * 64}},
                }
            )
        )
    text = "\n".join(grounding_section(results, "lerobot-tag-experiment"))
    assert "| prob0.1_seed1 | tag_pi0 | 0.1 | 1 | 3.80 | 2.90 | 0.76 | yes | `111111111111` |" in text
    assert "| prob0.1_seed2 | tag_pi0 | 0.1 | 2 | 3.80 | 0.40 | 0.11 | **no** | `222222222222` |" in text
    with_cells = ["prob0.1_seed1", "prob0.1_seed3"]
    assert "Not measured: prob0.1_seed3 (" in "\n".join(grounding_section(results, "x", with_cells))
    # the page carries it, and its cells still load (sensitivity.json is not a cell)
    page = write_report(results, results / "page.md", results / "img")
    assert "## Does each run read its instruction?" in page and "| **no** |" in page
    assert "Not measured: prob0.1_seed3, prob0_seed1, prob0_seed2 (" in page  # the runs without a record


def test_a_page_of_another_base_names_that_base_not_tag_pi0(results, tmp_path):
    for path in results.glob("*/*/*.json"):
        path.write_text(json.dumps({**json.loads(path.read_text()), "policy_type": "tag_smolvla"}))
    text = write_report(results, tmp_path / "results.md", tmp_path / "images")
    assert "# Results: TAG on tag_clutter (tiny tag_smolvla, CPU)" in text
    assert "| tag_smolvla (counterfactual_prob 0.1), w = 1.25, background | 70.0 [59, 79]" in text
    assert (
        "Training runs in these results: tag_smolvla (counterfactual_prob 0.1): seeds [1, 2]; "
        "baseline (plain smolvla training, prob 0): seeds [1, 2]."
    ) in text
    assert "Points of difference, tag_smolvla p=0.1" in text and "tag_smolvla unguided" in text
    assert "tag_pi0 (" not in text and "tag_pi0 p=" not in text and "tag_pi0 unguided" not in text
