"""What the TAG experiment trains and evaluates: settings, training runs, evaluation cells.

Every name here is also a path component (``results/<run>/<setting>/<cell>.json``), so a rerun
finds finished work by name and a report can be regenerated from the committed JSON alone.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..envs.settings import Setting, parse_setting
from ..reporting.layout import TrainRun, cell_name

GUIDANCE_SCALES = (1.0, 1.25, 1.5, 2.0, 3.0, 8.0)
UNCOND_MODES = ("background", "black", "erase", "gray_mask")
# The env streams an uncond mode reads at evaluation time (black needs none).
MODE_STREAMS = {"background": "background", "black": None, "erase": "erased", "gray_mask": "target_mask"}
# Guidance schedules as flow-time intervals (pi0 integrates t from 1, noise, to 0): a step whose start time
# t has t_lo < t <= t_hi is guided (--policy.guidance_interval); with 10 steps each half is 5 steps.
INTERVALS = {"all": None, "first_half": (0.5, 1.0), "second_half": (0.0, 0.5), "middle": (0.25, 0.75)}


@dataclass(frozen=True)
class Cell:
    """One evaluation: a guidance scale, an uncond mode (w = 1 has no uncond branch) and the steps it
    guides (an ``INTERVALS`` name; ``all`` is the paper's every step)."""

    guidance_scale: float
    uncond_mode: str
    interval: str = "all"
    # Evaluated for the guidance-schedule sweep only: the report keeps such cells out of the main tables,
    # whose seed matching they would otherwise narrow (the sweep may run on fewer training seeds).
    schedule: bool = False
    # A guidance variant of the guider sweep (a name of EvalPlan.guiders; "": TAG's default rule), with its
    # --policy.guider flags; such cells pool apart from the main tables too.
    guider: str = ""
    guider_args: tuple[str, ...] = ()

    def __post_init__(self):
        if self.interval not in INTERVALS:
            raise ValueError(f"Unknown guidance interval {self.interval!r}; use one of {list(INTERVALS)}.")

    @property
    def name(self) -> str:
        name = cell_name(self.guidance_scale, self.uncond_mode, self.interval)
        return f"{name}_guider_{self.guider}" if self.guider and self.guidance_scale != 1.0 else name

    @property
    def interval_bounds(self) -> list[float] | None:
        bounds = INTERVALS[self.interval]
        return None if bounds is None or self.guidance_scale == 1.0 else list(bounds)

    def policy_args(self) -> list[str]:
        args = [f"--policy.guidance_scale={self.guidance_scale:g}", f"--policy.uncond_mode={self.uncond_mode}"]
        if self.interval_bounds is not None:
            lo, hi = self.interval_bounds
            args.append(f"--policy.guidance_interval=[{lo:g},{hi:g}]")
        return args + list(self.guider_args)

    @property
    def reads_background(self) -> bool:
        return self.guidance_scale != 1.0 and MODE_STREAMS[self.uncond_mode] == "background"

    def env_stream_args(self, camera: str = "front") -> list[str]:
        stream = MODE_STREAMS[self.uncond_mode] if self.guidance_scale != 1.0 else None
        if stream is None:
            return []
        return [f"--env.{stream}=true", f"--env.stream_cameras=[{camera}]"]


def grid_cells(scales: list[float], modes: list[str]) -> list[Cell]:
    """Every (scale, mode) pair, with w = 1 once (it is plain pi0 whatever the mode)."""
    for m in modes:
        if m not in MODE_STREAMS:
            raise ValueError(f"Unknown uncond mode {m!r}; use some of {list(MODE_STREAMS)}.")
    cells = [Cell(1.0, modes[0])] if 1.0 in scales else []
    cells += [Cell(float(w), m) for w in scales if w != 1.0 for m in modes]
    return cells


@dataclass
class EvalPlan:
    """Which cells run in which settings, for which training runs.

    The full (scale x mode) grid runs in ``grid_settings``; the other settings (the per-perturbation
    bars) run ``suite_scales`` with ``suite_mode`` only, which keeps the evaluation affordable on a CPU.
    Runs trained with ``counterfactual_prob=0`` (the baseline) are evaluated at w = 1 only unless
    ``guide_baseline`` is set (guidance without calibration training). ``interval_settings`` get the
    guidance-schedule sweep: ``interval_scales`` x (every step and each of ``intervals``) in
    ``interval_mode``, and w = 1.
    """

    # Settings (nominal, d<N>, near, lookalike, a perturbation suite, joined with +) evaluated on the whole grid.
    grid_settings: list[str] = field(default_factory=lambda: ["nominal"])
    suite_settings: list[str] = field(default_factory=list)  # settings evaluated at suite_scales x suite_mode only
    guidance_scales: list[float] = field(default_factory=lambda: list(GUIDANCE_SCALES))  # the grid's scales w
    uncond_modes: list[str] = field(default_factory=lambda: list(UNCOND_MODES))  # the grid's uncond modes
    suite_scales: list[float] = field(default_factory=lambda: [1.0, 1.25])  # the scales of suite_settings
    suite_mode: str = "background"  # the uncond mode of suite_settings
    guide_baseline: bool = False  # also evaluate the counterfactual_prob=0 runs with guidance (w != 1)
    interval_settings: list[str] = field(default_factory=list)  # settings that get the guidance-schedule sweep
    interval_scales: list[float] = field(default_factory=lambda: [1.25, 2.0, 3.0])  # the sweep's scales w
    # The sweep's guided flow-time intervals besides every step: first_half, second_half, middle.
    intervals: list[str] = field(default_factory=lambda: ["first_half", "second_half", "middle"])
    interval_mode: str = "background"  # the sweep's uncond mode
    # The guider sweep (guidance variants, beyond the paper): guider_settings get guider_scales x each of
    # `guiders` (name -> its --policy.guider flags) in guider_mode, beside TAG's rule at the same w (the main
    # plan's cells where they exist) and w = 1.
    guider_settings: list[str] = field(default_factory=list)
    guider_scales: list[float] = field(default_factory=lambda: [1.25, 3.0, 8.0])  # the sweep's scales w
    guiders: dict[str, list[str]] = field(default_factory=dict)  # e.g. apg: [--policy.guider.type=apg, ...]
    guider_mode: str = "background"  # the sweep's uncond mode

    def cells(self, run: TrainRun) -> list[tuple[Setting, Cell]]:
        out: list[tuple[Setting, Cell]] = []
        grid = grid_cells(self.guidance_scales, self.uncond_modes)
        suite = grid_cells(self.suite_scales, [self.suite_mode])
        for name in self.grid_settings:
            out += [(parse_setting(name), c) for c in grid]
        for name in self.suite_settings:
            if name not in self.grid_settings:
                out += [(parse_setting(name), c) for c in suite]
        every = grid_cells([1.0, *self.interval_scales], [self.interval_mode])
        schedules = [Cell(c.guidance_scale, c.uncond_mode, schedule=True) for c in every]
        schedules += [
            Cell(c.guidance_scale, c.uncond_mode, i, schedule=True)
            for c in every
            if c.guidance_scale != 1.0
            for i in self.intervals
        ]
        for name in self.interval_settings:
            have = {c.name for s, c in out if s.name == name}
            out += [(parse_setting(name), c) for c in schedules if c.name not in have]
        rule = grid_cells([1.0, *self.guider_scales], [self.guider_mode])
        variants = [
            Cell(w, self.guider_mode, guider=g, guider_args=tuple(flags))
            for w in self.guider_scales
            if w != 1.0
            for g, flags in self.guiders.items()
        ]
        for name in self.guider_settings:
            have = {c.name for s, c in out if s.name == name}
            out += [(parse_setting(name), c) for c in [*rule, *variants] if c.name not in have]
        if run.counterfactual_prob == 0 and not self.guide_baseline:
            out = [(s, c) for s, c in out if c.guidance_scale == 1.0]
        return out
