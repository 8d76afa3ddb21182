"""The guider sweep: its cells in the plan (names, flags), pooled apart from the main tables, and its section."""

import json

import numpy as np

from lerobot_tag.experiment.cells import guider_sweep, load_cells, split_schedule_sweep
from lerobot_tag.experiment.guider_sweep import guider_section
from lerobot_tag.experiment.plan import EvalPlan
from lerobot_tag.reporting.layout import TrainRun

APG = ["--policy.guider.type=apg", "--policy.guider.eta=0.0"]


def test_the_plan_adds_each_guider_at_each_scale_beside_the_default_rule():
    plan = EvalPlan(
        grid_settings=[],
        suite_settings=["d6"],
        suite_scales=[1.0, 1.25],
        guider_settings=["d6", "near"],
        guider_scales=[1.25, 3.0],
        guiders={"apg": APG},
    )
    cells = plan.cells(TrainRun(0.1, 1))
    names = {setting: sorted(c.name for s, c in cells if s.name == setting) for setting in ("d6", "near")}
    expected = ["w1", "w1.25_background", "w1.25_background_guider_apg", "w3_background", "w3_background_guider_apg"]
    assert names == {"d6": expected, "near": expected}  # d6's w = 1 and 1.25 (suite cells) are not doubled
    cell = next(c for _, c in plan.cells(TrainRun(0.1, 1)) if c.name == "w3_background_guider_apg")
    assert cell.policy_args() == ["--policy.guidance_scale=3", "--policy.uncond_mode=background", *APG]


def _write(root, setting, scale, successes, guider=None):
    run = "prob0.1_seed1"
    name = "w1" if scale == 1 else f"w{scale:g}_background" + (f"_guider_{guider}" if guider else "")
    path = root / run / setting / f"{name}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    cell = {
        "run": run,
        "counterfactual_prob": 0.1,
        "train_seed": 1,
        "setting": {"name": setting},
        "guidance_scale": scale,
        "uncond_mode": "background" if scale != 1 else None,
        "episodes": [
            {
                "episode_seed": i,
                "instruction": "go to the red block",
                "is_success": bool(s),
                "wrong_object": not s,
                "near_miss": False,
                "process_score": float(s),
            }
            for i, s in enumerate(successes)
        ],
    }
    if guider:
        cell.update(guider=guider, guider_args=APG, guider_sweep=True)
    path.write_text(json.dumps(cell))


def test_guider_cells_pool_apart_and_are_compared_scene_by_scene_with_the_default_rule(tmp_path):
    base = np.zeros(40, dtype=int)
    base[:10] = 1
    _write(tmp_path, "d6", 1.0, base)
    rule = base.copy()
    rule[10:14] = 1  # TAG at w = 8: 14 successes
    _write(tmp_path, "d6", 8.0, rule)
    variant = rule.copy()
    variant[14:24] = 1  # apg at w = 8: 10 more
    _write(tmp_path, "d6", 8.0, variant, guider="apg")
    cells = load_cells(tmp_path)
    main, schedules = split_schedule_sweep(cells)
    assert len(main) == 2 and not schedules and len(guider_sweep(cells)) == 1  # the main tables never see it
    text = "\n".join(guider_section(guider_sweep(cells), main))
    assert "| `d6` | 8 | apg | 60.0 | 40.0 | +10 / -0 (p 0.002) | +0 / -10 (p 0.002) |" in text
    assert "| `d6` | TAG (default) | 25.0 | 35.0 |" in text and "| `d6` | apg | 25.0 | 60.0 |" in text
    assert guider_section([], main) == []
