"""The evidence of each primary claim of a results page, from the cells' per-episode outcomes.

Claims come from the config's ``primary_claims`` (:class:`~lerobot_tag.reporting.verdict.ClaimSpec`); each
``kind`` is a comparison of cells, computed here at its unit of evidence:

- ``guidance``: a guided cell against the same checkpoint's unguided cell, scene by scene (scenes of these
  checkpoints);
- ``uncond``: one uncond mode against another at the same w, same checkpoints (scenes);
- ``scale``: a large w against a small one, same checkpoints (scenes);
- ``swap``: the swap's arm against the baseline arm, unguided, by training seed (seeds);
- ``arm``: another arm's cell (e.g. Telea-inpainted counterfactuals) against this page's, by seed (seeds);
- ``bases``: the guidance effect of each other base against this page's base (seeds), the difference of
  the effects, never a difference of two verdicts.

Scenes are paired by (episode seed, instruction) within a training seed. Only the every-step cells
count (the schedule sweep's cells are not the paper's guidance).
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..reporting.stats import Estimate, effects_difference, scene_estimate, seed_difference, seed_estimate
from ..reporting.verdict import ClaimSpec, Verdict, verdicts
from .cells import load_cells

Index = dict[tuple, dict]  # (prob, seed, setting, scale, mode) -> cell
KINDS = ("guidance", "uncond", "scale", "swap", "arm", "bases")


@dataclass
class PrimaryClaim:
    """A ``primary_claims`` entry of an experiment config (``--config_path``): the claim's sentence, its kind
    of comparison (``KINDS``, see the module docstring) with that kind's parameters, and its direction."""

    name: str = ""  # an identifier
    text: str = ""  # the sentence the page shows
    kind: str = "guidance"
    direction: str = "up"  # up | down | same | not_below (lerobot_tag.reporting.verdict)
    metric: str = "is_success"  # is_success | wrong_object | near_miss
    margin: float = 5.0  # points, for same / not_below
    prob: float = 0.1  # the TAG arm's counterfactual_prob
    baseline_prob: float = 0.0  # swap: the baseline arm's
    scale: float = 1.25  # guidance, uncond, arm, bases: the guided cell's w
    mode: str = "background"  # guidance, scale, arm, bases: its uncond mode
    static: str = "background"  # uncond: the static mode
    realtime: str = "erase"  # uncond: the real-time mode
    low: float = 1.25  # scale: the small w
    high: float = 8.0  # scale: the large w
    arm: str = ""  # arm: the label of the config's ``arms`` entry
    settings: list[str] | None = None  # None: every setting both cells have
    bases: list[str] | None = None  # bases: which of the config's ``bases`` (None: all)

    def spec(self) -> ClaimSpec:
        if self.kind not in KINDS:
            raise ValueError(f"primary claim {self.name!r}: kind {self.kind!r} is not one of {KINDS}")
        generic = {"name", "text", "kind", "direction", "metric", "margin"}
        values = asdict(self)
        params = {k: v for k, v in values.items() if k not in generic and v is not None}
        return ClaimSpec(**{k: values[k] for k in generic}, params=params)


def index(cells: list[dict]) -> Index:
    out: Index = {}
    for c in cells:
        if c.get("interval", "all") != "all" or c.get("schedule_sweep") or c.get("guider_sweep"):
            continue
        scale = float(c["guidance_scale"])
        mode = c["uncond_mode"] if scale != 1.0 else None
        out[(float(c["counterfactual_prob"]), int(c["train_seed"]), c["setting"]["name"], scale, mode)] = c
    return out


def _outcomes(cell: dict, metric: str) -> dict[tuple, bool]:
    return {(e["episode_seed"], e["instruction"]): bool(e[metric]) for e in cell["episodes"]}


def _diffs(before: dict, after: dict, metric: str) -> np.ndarray:
    """after - before (1, 0, -1) on the scenes both cells played, in a fixed order."""
    a, b = _outcomes(after, metric), _outcomes(before, metric)
    common = sorted(a.keys() & b.keys())
    return np.array([int(a[k]) - int(b[k]) for k in common], dtype=float)


def per_seed_diffs(
    before_idx: Index, after_idx: Index, before: tuple, after: tuple, settings: list[str] | None, metric: str
) -> dict[int, np.ndarray]:
    """Per training seed, ``after`` (prob, scale, mode) minus ``before`` scene by scene, over the settings both
    have (``settings``: only these); ``after`` may come from another arm's cells (``after_idx``)."""
    out: dict[int, list[np.ndarray]] = defaultdict(list)
    for prob, seed, setting, scale, mode in sorted(before_idx, key=str):
        if (prob, scale, mode) != before or (settings is not None and setting not in settings):
            continue
        a = after_idx.get((after[0], seed, setting, after[1], after[2]))
        if a is not None:
            out[seed].append(_diffs(before_idx[(prob, seed, setting, scale, mode)], a, metric))
    return {seed: np.concatenate(d) for seed, d in out.items()}


def _cells_of(spec: ClaimSpec, idx: Index, before: tuple, after: tuple, other: Index | None = None) -> dict:
    after_idx = other if other is not None else idx
    return per_seed_diffs(idx, after_idx, before, after, spec.params.get("settings"), spec.metric)


def _missing(what: str) -> tuple[None, str]:
    return None, what


def evidence(
    spec: ClaimSpec, cells: list[dict], arms: dict[str, list[dict]], bases: dict[str, list[dict]]
) -> tuple[Estimate | None, str]:
    """The estimate of one claim (or None and why it cannot be computed). ``arms`` maps an arm's label, ``bases``
    a base's policy type, to its cells."""
    idx, p = index(cells), spec.params
    prob = float(p.get("prob", 0.1))
    scale, mode = float(p.get("scale", 1.25)), p.get("mode", "background")
    if spec.kind in ("guidance", "uncond", "scale"):
        if spec.kind == "guidance":
            before, after = (prob, 1.0, None), (prob, scale, mode)
        elif spec.kind == "uncond":
            before, after = (prob, scale, p.get("realtime", "erase")), (prob, scale, p.get("static", mode))
        else:
            low, high = float(p.get("low", 1.25)), float(p.get("high", 8.0))
            largest = max((k[3] for k in idx if k[0] == prob and k[4] == mode), default=None)
            if largest is None or largest < high:
                return _missing(f"no cells at w = {high:g} with {mode} (the largest tested is {largest:g})")
            before, after = (prob, low, mode), (prob, high, mode)
        per_seed = _cells_of(spec, idx, before, after)
        if not per_seed:
            return _missing(f"no cells of {after} against {before}")
        est = scene_estimate(np.concatenate([per_seed[s] for s in sorted(per_seed)]))
        return _with(est, f"{len(per_seed)} checkpoints"), ""
    if spec.kind == "swap":
        per_seed = _cells_of(spec, idx, (float(p.get("baseline_prob", 0.0)), 1.0, None), (prob, 1.0, None))
        return (seed_estimate(per_seed), "") if per_seed else _missing("no baseline (prob 0) cells")
    if spec.kind == "arm":
        label = p["arm"]
        if label not in arms:
            return _missing(f"the {label} arm has no cells")
        per_seed = _cells_of(spec, idx, (prob, scale, mode), (prob, scale, mode), other=index(arms[label]))
        return (seed_estimate(per_seed), "") if per_seed else _missing(f"no common cells with the {label} arm")
    if spec.kind == "bases":
        wanted = p.get("bases") or list(bases)
        return _bases(spec, idx, {b: index(c) for b, c in bases.items() if b in wanted})
    raise ValueError(f"primary claim {spec.name!r}: unknown kind {spec.kind!r}")


def _with(est: Estimate, note: str) -> Estimate:
    return Estimate(est.effect, est.low, est.high, est.p, est.unit, est.n, f"{est.detail}; {note}")


def _bases(spec: ClaimSpec, own: Index, bases: dict[str, Index]) -> tuple[Estimate | None, str]:
    """This page's guidance effect against each other base's (both over their own training seeds); the pair
    with the smallest p, Bonferroni-adjusted over the pairs, stands for the claim."""
    p = spec.params
    prob, scale, mode = float(p.get("prob", 0.1)), float(p.get("scale", 1.25)), p.get("mode", "background")
    before, after = (prob, 1.0, None), (prob, scale, mode)
    mine = _cells_of(spec, own, before, after)
    if not mine or not bases:
        return _missing("no guided cells of the other bases")
    rows = []
    for name, idx in sorted(bases.items()):
        theirs = _cells_of(spec, idx, before, after)
        if not theirs:
            continue
        est = seed_difference(theirs, mine)
        scenes = [np.concatenate(list(d.values())) for d in (theirs, mine)]
        rows.append((name, est, effects_difference(scenes)))
    if not rows:
        return _missing("no guided cells of the other bases")
    name, best, _ = min(rows, key=lambda r: r[1].p)
    detail = "; ".join(
        f"{n} minus this base {100 * e.effect:+.1f} [{100 * e.low:+.1f}, {100 * e.high:+.1f}] "
        f"(scenes of these checkpoints, Welch test of the two effects p {fp:.2g})"
        for n, e, fp in rows
    )
    adjusted = min(1.0, best.p * len(rows))
    return Estimate(best.effect, best.low, best.high, adjusted, "seeds", best.n, f"{name} shown; {detail}"), ""


def page_verdicts(
    claims: list[dict], results_dir: Path, arms: dict[str, Path], bases: dict[str, Path]
) -> list[Verdict]:
    """The verdicts of a page's primary claims (config entries), Holm over the page's family."""
    cells = load_cells(results_dir)
    specs = [PrimaryClaim(**c).spec() for c in claims]

    def loaded(folders: dict[str, Path]) -> dict[str, list[dict]]:
        return {k: load_cells(Path(f)) for k, f in folders.items() if any(Path(f).glob("*/*/*.json"))}

    arm_cells, base_cells = loaded(arms), loaded(bases)
    return verdicts([(s, *evidence(s, cells, arm_cells, base_cells)) for s in specs])
