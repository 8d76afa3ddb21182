"""The cross-base section: each base's unguided, guided and baseline cells, scene by scene, from its own folder."""

import json

import numpy as np

from lerobot_tag.experiment.bases import bases_section


def _cell(root, policy, prob, seed, setting, scale, mode, success, wrong=None):
    n = len(success)
    wrong = np.zeros(n, bool) if wrong is None else np.asarray(wrong, bool)
    run = (f"prob{prob:g}_seed{seed}" if policy == "tag_pi0" else f"{policy}_prob{prob:g}_seed{seed}")
    name = "w1" if scale == 1 else f"w{scale:g}_{mode}"
    path = root / run / setting / f"{name}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    episodes = [{"episode_seed": i, "instruction": "go to the red block", "steps": 20, "is_success": bool(s),
                 "wrong_object": bool(w), "near_miss": False, "process_score": 1.0 if s else 0.5}
                for i, (s, w) in enumerate(zip(success, wrong, strict=True))]
    path.write_text(json.dumps({
        "run": run, "policy_type": policy, "counterfactual_prob": prob, "train_seed": seed,
        "setting": {"name": setting}, "guidance_scale": scale, "uncond_mode": mode, "n_episodes": n,
        "episodes": episodes}))


def _arange(n, k, first=0):
    return (np.arange(n) >= first) & (np.arange(n) < first + k)


def _base(root, policy, w1, w125, w2, base0):
    """Two seeds of 10 scenes each on d6; the numbers are successes per seed, the first scenes of each cell, and
    every other scene reaches a wrong object."""
    for seed in (1, 2):
        for prob, scale, mode, k in ((0.1, 1.0, None, w1), (0.1, 1.25, "background", w125),
                                     (0.1, 2.0, "background", w2), (0.0, 1.0, None, base0)):
            success = _arange(10, k[seed - 1])
            _cell(root, policy, prob, seed, "d6", scale, mode, success, wrong=~success)


def test_one_row_per_base_with_per_seed_success_and_paired_tests(tmp_path):
    pi0, pi05 = tmp_path / "pi0", tmp_path / "pi05"
    _base(pi0, "tag_pi0", w1=(5, 3), w125=(6, 5), w2=(8, 4), base0=(2, 2))
    _base(pi05, "tag_pi05", w1=(8, 0), w125=(8, 0), w2=(4, 0), base0=(8, 0))
    image = tmp_path / "img" / "bases.png"
    text = "\n".join(bases_section({"tag_pi0": pi0, "tag_pi05": pi05, "tag_smolvla": tmp_path / "none"}, image,
                                   commands={"tag_smolvla": "lerobot-tag-experiment --config_path=x.yaml"}))
    # tag_pi0: unguided 8/20 (seeds 50 / 30); best guided w = 2 at 12/20; wrong object 12/20 at w = 1;
    # w = 1.25 gains 1 + 2 scenes and loses none; wrong object: the 3 scenes gained were wrong at w = 1.
    assert ("| `d6` | tag_pi0 | 2 | 40 (50 / 30) | 60 (w = 2, background) | 60 | +3 / -0 (p 0.25) | +0 / -3 (p 0.25) "
            "| 20 | +4 / -0 (p 0.12) |") in text
    # tag_pi05: seed 2 never succeeds, w = 2 loses 4 scenes of seed 1, so the best guided cell is w = 1.25's tie
    assert ("| `d6` | tag_pi05 | 2 | 40 (80 / 0) | 40 (w = 1.25, background) | 60 | +0 / -0 (p 1) | +0 / -0 (p 1) "
            "| 40 | +0 / -0 (p 1) |") in text  # the swap changes nothing on this base either
    assert "- tag_smolvla: not evaluated yet: `lerobot-tag-experiment --config_path=x.yaml` trains" in text
    assert image.is_file()


def test_one_base_alone_is_not_compared(tmp_path):
    _base(tmp_path / "pi0", "tag_pi0", w1=(5, 3), w125=(6, 5), w2=(8, 4), base0=(2, 2))
    text = "\n".join(bases_section({"tag_pi0": tmp_path / "pi0", "tag_pi05": tmp_path / "pi05"}))
    assert "Not enough bases evaluated yet" in text and "- tag_pi05: not evaluated yet." in text
    assert "| `d6` |" not in text
