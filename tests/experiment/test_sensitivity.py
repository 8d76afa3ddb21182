"""The sensitivity check on a tiny random tag_pi0, through the policy's real guided path."""

import pytest
from policy.helpers import (  # tests/ is on sys.path (rootdir packages)
    make_policy,
    preprocess,
    raw_observation,
)

from lerobot_tag.experiment.sensitivity import chunk_sensitivity


@pytest.fixture
def policy():
    return make_policy(seed=0, guidance_scale=1.5, uncond_mode="erase")


def _run(policy, other, scales=(1.0, 2.0)):
    obs = raw_observation(batch_size=3)
    return chunk_sensitivity(
        policy, lambda b: preprocess(policy, b), obs, obs["task"], other, list(scales), ["background", "black"]
    )


def test_same_noise_makes_changes_come_from_the_input_alone(policy):
    out = _run(policy, ["go to the red block"] * 3)
    assert out["episodes"] == 3 and out["chunk_norm"] > 0
    assert out["instruction_change"] == pytest.approx(0.0, abs=1e-6)  # same instruction, same chunk
    for mode in ("background", "black"):
        assert out["guidance_change"][mode]["1"] == pytest.approx(0.0, abs=1e-6)  # w = 1 is plain pi0
        assert out["guidance_change"][mode]["2"] > 1e-4  # the uncond branch moves the chunk


def test_another_instruction_moves_the_chunk_and_settings_are_restored(policy):
    out = _run(policy, ["go to the blue block"] * 3)
    assert out["instruction_change"] > 1e-4
    assert (policy.config.guidance_scale, policy.config.uncond_mode) == (1.5, "erase")


def test_the_command_runs_on_the_shipped_checkpoint_in_the_built_in_env(monkeypatch, capsys):
    """The env and checkpoint half: held-out episodes of tag_clutter, a distractor in each scene named."""
    import json
    import sys
    from pathlib import Path

    from lerobot_tag.experiment import sensitivity

    ckpt = Path(__file__).resolve().parents[2] / "checkpoints" / "tag_pi0_tiny_reach"
    monkeypatch.setattr(
        sys,
        "argv",
        ["sensitivity", f"--policy_path={ckpt}", "--episodes=3", "--scales", "1.25", "--modes", "background", "erase"],
    )
    sensitivity.main()
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert result["episodes"] == 3 and result["num_distractors"] == 3
    assert result["instruction_change"] > 0.05  # the shipped model reads its instruction
    assert set(result["guidance_change"]) == {"background", "erase"}
    assert all(v > 0 for by_w in result["guidance_change"].values() for v in by_w.values())
    with pytest.raises(SystemExit, match="Unknown uncond modes"):
        monkeypatch.setattr(sys, "argv", ["sensitivity", f"--policy_path={ckpt}", "--modes", "grey"])
        sensitivity.main()
