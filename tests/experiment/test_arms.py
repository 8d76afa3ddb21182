"""The inpainted arm's page section: every cell of the arm against the exact arm's, seed by seed and scene by
scene, and TAG's two gains measured inside each arm."""

from lerobot_tag.experiment.arms import arm_section

from .test_report import _cell


def test_arm_section_pairs_the_arms_by_seed_and_scene(tmp_path):
    exact, telea = tmp_path / "exact", tmp_path / "telea"
    for seed in (1, 2):
        _cell(exact, 0.0, seed, "d6", 1.0, None, 0.25)
        _cell(exact, 0.1, seed, "d6", 1.0, None, 0.5)
        _cell(exact, 0.1, seed, "d6", 1.25, "background", 0.6)
        _cell(telea, 0.1, seed, "d6", 1.0, None, 0.5, first=10)  # the same rate on other scenes: +10 / -10
        _cell(telea, 0.1, seed, "d6", 1.25, "background", 0.4)
    _cell(exact, 0.1, 3, "d6", 1.25, "background", 0.6)  # a seed the inpainted arm has not run is left out
    lines = arm_section(exact, telea, "Telea", "lerobot-tag-experiment ...")
    text = "\n".join(lines)
    assert lines[0] == "## Inpainted counterfactuals (Telea) against exact ones"
    # w = 1, seed 1 (40 scenes): exact succeeds on scenes 0-19, telea on 10-29
    assert "| `d6` | w = 1 | 1 | 50 | 50 | +10 / -10 (p 1) |  |  |" in text
    # w = 1.25: exact succeeds on scenes 0-23 of each seed, telea on 0-15: telea loses 8 a seed, gains none
    assert "| `d6` | w = 1.25, background | 1 | 60 | 40 | +0 / -8 (p 0.0078) |" in text
    assert "| `d6` | w = 1.25, background | 2 seeds | 60 | 40 | +0 / -16 (p < 1e-4) |" in text
    # guidance inside each arm, against the arm's own w = 1: exact 0-19 -> 0-23, telea 10-29 -> 0-15
    row = next(ln for ln in lines if ln.startswith("| `d6` | w = 1.25, background | 1 |"))
    assert row.endswith("| +4 / -0 (p 0.12) | +10 / -14 (p 0.54) |")
    # the swap against the shared baseline (the exact arm's prob 0: scenes 0-9)
    assert "| `d6` | 1 | 25 | +10 / -0 (p 0.002) | +20 / -10 (p 0.099) |" in text
    assert not any(ln.startswith("| `d6` | w = 1.25, background | 3 |") for ln in lines)  # telea never ran seed 3


def test_arm_section_says_how_to_run_an_arm_not_yet_evaluated(tmp_path):
    (tmp_path / "exact").mkdir()
    lines = arm_section(tmp_path / "exact", tmp_path / "telea", "Telea", "lerobot-tag-experiment --config_path=x")
    assert "Not evaluated yet: `lerobot-tag-experiment --config_path=x`" in lines[2]


def test_a_pooled_row_says_which_seeds_the_exact_arm_lacks(tmp_path):
    exact, telea = tmp_path / "exact", tmp_path / "telea"
    for seed in (1, 2):
        _cell(exact, 0.1, seed, "near", 1.0, None, 0.5)
        _cell(telea, 0.1, seed, "near", 1.0, None, 0.5)
        _cell(telea, 0.1, seed, "near", 2.0, "background", 0.4)
    _cell(exact, 0.1, 1, "near", 2.0, "background", 0.6)  # the exact arm has w = 2 on seed 1 only
    text = "\n".join(arm_section(exact, telea, "Telea", "lerobot-tag-experiment ..."))
    assert "| `near` | w = 2, background | 2 seeds (exact: 1) | 60 | 40 |" in text
    assert "| `near` | w = 1 | 2 seeds | 50 | 50 |" in text  # both arms have both seeds: no remark
