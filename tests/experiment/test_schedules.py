"""The guidance-schedule sweep: its cells in the plan, its CLI arguments, and its own section of the page."""

import json

import pytest

from lerobot_tag.experiment.plan import INTERVALS, Cell, EvalPlan
from lerobot_tag.experiment.report import write_report
from lerobot_tag.reporting.layout import TrainRun

from .test_report import _cell


def test_the_plan_adds_each_schedule_once_and_passes_the_interval_to_the_policy():
    plan = EvalPlan(
        grid_settings=["d6"],
        guidance_scales=[1.0, 1.25, 2.0],
        uncond_modes=["background"],
        interval_settings=["d6", "near"],
        interval_scales=[1.25, 2.0],
    )
    cells = plan.cells(TrainRun(0.1, 1))
    names = [(s.name, c.name) for s, c in cells]
    assert len(names) == len(set(names))  # d6's every-step cells are the grid's, not evaluated twice
    d6 = {c.name: c for s, c in cells if s.name == "d6"}
    assert not d6["w2_background"].schedule and d6["w2_background_middle"].schedule
    near = {c.name for s, c in cells if s.name == "near"}
    assert near == {"w1", "w1.25_background", "w2_background"} | {
        f"w{w}_background_{i}" for w in ("1.25", "2") for i in ("first_half", "second_half", "middle")
    }
    assert Cell(2.0, "background", "first_half").policy_args()[-1] == "--policy.guidance_interval=[0.5,1]"
    assert Cell(2.0, "background").interval_bounds is None and Cell(1.0, "background", "middle").name == "w1"
    assert [(s.name, c.name) for s, c in plan.cells(TrainRun(0.0, 1))] == [("d6", "w1"), ("near", "w1")]
    with pytest.raises(ValueError, match="Unknown guidance interval"):
        Cell(2.0, "background", "early")
    assert set(INTERVALS) == {"all", "first_half", "second_half", "middle"}


def _sweep_cell(tmp, seed, setting, scale, interval, rate, first=0):
    staging = tmp.parent / "staging"
    _cell(staging, 0.1, seed, setting, scale, "background", rate, first=first)
    name = "w1" if scale == 1 else f"w{scale:g}_background"
    path = staging / f"prob0.1_seed{seed}" / setting / f"{name}.json"
    data = json.loads(path.read_text())
    data.update(interval=interval, schedule_sweep=True, guidance_interval=list(INTERVALS[interval] or [0, 1]))
    path.unlink()
    (tmp / path.relative_to(staging).parent / f"{name}_{interval}.json").write_text(json.dumps(data))


def test_the_schedule_section_stays_apart_from_the_main_tables(tmp_path):
    tmp_path = tmp_path / "results"
    """Two seeds in the main plan, one in the sweep: the main tables keep both seeds, the sweep's section
    borrows seed 1's every-step cell and compares each schedule with it scene by scene."""
    for seed in (1, 2):
        _cell(tmp_path, 0.1, seed, "d6", 1.0, "background", 0.5)
        _cell(tmp_path, 0.1, seed, "d6", 2.0, "background", 0.6)
        _cell(tmp_path, 0.1, seed, "d6", 8.0, "background", 0.2)  # a scale the sweep did not run
    _sweep_cell(tmp_path, 1, "d6", 2.0, "first_half", 0.6, first=10)  # same rate, other scenes: +10 / -10
    _sweep_cell(tmp_path, 1, "d6", 2.0, "second_half", 0.3)
    text = write_report(tmp_path, tmp_path / "results.md", tmp_path / "images")
    main, schedules = text.split("## Guidance schedules")
    schedules = schedules.split("## Against the paper's claims")[0]
    assert "| `d6` | 50.0 [39, 61] / 0 | 60.0 [49, 70] / 0 | 20.0 [13, 30] / 0 | 1, 2 |" in main  # both seeds
    assert "first_half" not in main
    assert "training seeds 1\n" in schedules
    rows = {line.split(" | ")[0].strip("| "): line for line in schedules.splitlines() if line.startswith("| ")}
    assert rows["all (every step)"].split(" | ")[1].startswith("60.0 [")
    assert "+10 / -10, p = 1" in rows["first_half (t in (0.5, 1])"]
    assert "+0 / -12" in rows["second_half (t in (0, 0.5])"]
    assert "w = 8" not in schedules
