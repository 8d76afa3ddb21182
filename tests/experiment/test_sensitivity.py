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
    return chunk_sensitivity(policy, lambda b: preprocess(policy, b), obs, obs["task"], other,
                             list(scales), ["background", "black"])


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
