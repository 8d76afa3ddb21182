"""The verdict rule and the statistics under it, on synthetic cells whose effects are known."""

import json
from pathlib import Path

import numpy as np
import pytest

from lerobot_tag.experiment.verdicts import page_verdicts
from lerobot_tag.reporting.pvalues import collecting, pval
from lerobot_tag.reporting.stats import (
    benjamini_hochberg,
    changes,
    effects_difference,
    holm,
    scene_estimate,
    seed_estimate,
    sign_test,
)
from lerobot_tag.reporting.verdict import ClaimSpec, verdicts

N = 200  # scenes per cell


def _cell(
    root: Path, prob: float, seed: int, setting: str, scale: float, mode, successes: np.ndarray, policy="tag_pi0"
):
    run = f"prob{prob:g}_seed{seed}" if policy == "tag_pi0" else f"{policy}_prob{prob:g}_seed{seed}"
    name = "w1" if scale == 1.0 else f"w{scale:g}_{mode}"
    path = root / run / setting / f"{name}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    episodes = [
        {
            "episode_seed": i,
            "instruction": "go to the red block",
            "is_success": bool(s),
            "wrong_object": False,
            "near_miss": False,
            "process_score": float(s),
        }
        for i, s in enumerate(successes)
    ]
    cell = {
        "run": run,
        "counterfactual_prob": prob,
        "train_seed": seed,
        "setting": {"name": setting},
        "guidance_scale": scale,
        "uncond_mode": mode,
        "policy_type": policy,
        "episodes": episodes,
    }
    path.write_text(json.dumps(cell))


def _flip(base: np.ndarray, up: int, rng) -> np.ndarray:
    """``base`` with ``up`` failures turned into successes (random scenes)."""
    out = base.copy()
    out[rng.choice(np.flatnonzero(out == 0), size=up, replace=False)] = 1
    return out


def _page(tmp_path, gains_by_seed: dict[int, int], swap_by_seed: dict[int, int], policy="tag_pi0"):
    rng = np.random.default_rng(0)
    root = tmp_path / policy
    for seed in gains_by_seed:
        base = (rng.random(N) < 0.4).astype(int)
        _cell(root, 0.0, seed, "d6", 1.0, None, base, policy)
        unguided = _flip(base, swap_by_seed[seed], rng)
        _cell(root, 0.1, seed, "d6", 1.0, None, unguided, policy)
        _cell(root, 0.1, seed, "d6", 1.25, "background", _flip(unguided, gains_by_seed[seed], rng), policy)
    return root


GUIDANCE = {"name": "g", "text": "guidance raises success", "kind": "guidance", "direction": "up"}
SWAP = {"name": "s", "text": "the swap raises success", "kind": "swap", "direction": "up"}


def test_a_true_effect_is_shown_and_a_null_is_not(tmp_path):
    root = _page(tmp_path, {1: 25, 2: 25, 3: 25}, {1: 0, 2: 0, 3: 0})
    guidance, swap = page_verdicts([GUIDANCE, SWAP], root, {}, {})
    assert guidance.verdict == "holds" and guidance.estimate.unit == "scenes" and guidance.estimate.n == 3 * N
    assert guidance.estimate.effect == pytest.approx(75 / (3 * N))
    assert swap.verdict == "not shown" and swap.estimate.effect == 0  # no swap effect was planted
    assert swap.estimate.unit == "seeds" and swap.estimate.n == 3


def test_the_other_sign_is_contradicted():
    est = scene_estimate(np.array([-1.0] * 40 + [0.0] * 160))
    (v,) = verdicts([(ClaimSpec("g", "guidance raises success", "guidance", "up"), est, "")])
    assert v.verdict == "contradicted"


def test_a_recipe_effect_one_seed_carries_is_not_shown_though_the_pooled_sign_test_is_small(tmp_path):
    # the swap gains 40 scenes on seed 1 and nothing on seeds 2 and 3: pooled over scenes it looks certain
    root = _page(tmp_path, {1: 0, 2: 0, 3: 0}, {1: 40, 2: 0, 3: 0})
    (swap,) = page_verdicts([SWAP], root, {}, {})
    assert sign_test(40, 0) < 1e-6  # what pooling the three seeds' scenes as independent pairs would say
    assert swap.estimate.low <= 0 <= swap.estimate.high  # the hierarchical interval covers 0
    assert swap.verdict == "not shown"
    assert swap.estimate.detail == "per seed +20, +0, +0"


def test_bases_whose_verdicts_differ_but_whose_effects_do_not_are_not_contradicted(tmp_path):
    # Both bases gain 12 scenes per seed: whatever each base's own verdict, the difference of their effects is zero,
    # and "the same across bases" is not contradicted.
    pi0 = _page(tmp_path, {1: 12, 2: 12, 3: 12}, {1: 0, 2: 0, 3: 0})
    pi05 = _page(tmp_path, {1: 12, 2: 12, 3: 12}, {1: 0, 2: 0, 3: 0}, policy="tag_pi05")
    same = {"name": "b", "text": "same across bases", "kind": "bases", "direction": "same", "margin": 5}
    (v,) = page_verdicts([same], pi0, {}, {"tag_pi05": pi05})
    assert v.verdict != "contradicted"
    assert v.estimate.effect == pytest.approx(0.0)
    # a per-base difference of verdicts is not a difference of effects: +8/-0 over 40 scenes vs +4/-0 over 20
    assert sign_test(8, 0) < 0.05 < sign_test(4, 0)
    assert effects_difference([changes(8, 0, 40), changes(4, 0, 20)]) == pytest.approx(1.0)


def test_bases_whose_effects_differ_contradict_sameness(tmp_path):
    pi0 = _page(tmp_path, {1: 40, 2: 40, 3: 40}, {1: 0, 2: 0, 3: 0})
    pi05 = _page(tmp_path, {1: 0, 2: 0, 3: 0}, {1: 0, 2: 0, 3: 0}, policy="tag_pi05")
    same = {"name": "b", "text": "same across bases", "kind": "bases", "direction": "same", "margin": 5}
    (v,) = page_verdicts([same], pi0, {}, {"tag_pi05": pi05})
    assert v.verdict == "contradicted" and v.estimate.effect == pytest.approx(-0.2)


def test_a_seed_claim_needs_three_seeds():
    est = seed_estimate({1: np.array([1.0] * 50 + [0.0] * 50), 2: np.array([1.0] * 50 + [0.0] * 50)})
    (v,) = verdicts([(ClaimSpec("s", "swap", "swap", "up"), est, "")])
    assert v.verdict == "not shown" and "2 training seeds" in v.reason


def test_missing_cells_are_not_tested_and_leave_the_family(tmp_path):
    root = _page(tmp_path, {1: 25, 2: 25, 3: 25}, {1: 0, 2: 0, 3: 0})
    falls = {"name": "f", "text": "falls off", "kind": "scale", "direction": "down", "settings": ["d6"]}
    guidance, fall = page_verdicts([GUIDANCE, falls], root, {}, {})
    assert fall.verdict == "not tested" and "no cells at w = 8" in fall.reason
    assert guidance.adjusted_p == pytest.approx(guidance.estimate.p)  # a family of one


def test_holm_and_benjamini_hochberg_are_statsmodels_corrections():
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert benjamini_hochberg([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.04, 0.04])


def test_a_page_puts_each_exploratory_p_values_q_beside_it():
    with collecting() as family:
        text = f"a {pval(0.01)}, b {pval(0.04)}, c {pval(0.03)}, d {pval(1e-6, floor=1e-4)}"
    assert family.finish(text) == "a 0.01 (q 0.02), b 0.04 (q 0.04), c 0.03 (q 0.04), d < 1e-4 (q < 1e-4)"
    assert pval(0.01) == "0.01"  # outside a page: the plain number
