"""Guidance intervals: guide only the Euler steps whose flow time lies in (t_lo, t_hi], the plain cond
velocity elsewhere, with the uncond branch not computed there."""

import pytest
import torch

from lerobot_tag import naming

from .helpers import FRONT, expected_uncond_front, make_config, make_policy, noise_for, preprocess, raw_observation

# The TAG contract: these run on tests/policy/toy's fourth type too.
pytestmark = pytest.mark.contract


def test_the_interval_picks_steps_by_their_start_time_as_diffusers_start_stop_do():
    def steps(interval, n=10):
        return make_config(guidance_interval=interval).guided_steps(n)

    assert steps(None) == [True] * 10 and steps([0.0, 1.0]) == [True] * 10
    assert steps([0.5, 1.0]) == [True] * 5 + [False] * 5  # t = 1.0 .. 0.6: the first half
    assert steps([0.0, 0.5]) == [False] * 5 + [True] * 5  # t = 0.5 .. 0.1: the second half
    assert steps([0.25, 0.75]) == [False, False, False, True, True, True, True, True, False, False]
    # diffusers' guiders guide steps in [int(start * n), int(stop * n)) with start = 1 - t_hi, stop = 1 - t_lo
    # (in exact arithmetic: int() of the float product truncates 1.9999999999999996 to 1)
    from fractions import Fraction

    for lo, hi in [(0.3, 0.8), (0.0, 0.5), (0.1, 0.9)]:
        start, stop = 1 - Fraction(str(hi)), 1 - Fraction(str(lo))
        assert steps([lo, hi]) == [int(start * 10) <= s < int(stop * 10) for s in range(10)]
    assert not make_config(guidance_interval=[0.0, 0.0]).guides
    assert not make_config(guidance_scale=1.0).guides and make_config().guides


@pytest.mark.parametrize("interval", [[0, 1], [2, 3], [0.8, 0.2], [0.5]])
def test_bad_intervals_are_refused(interval):
    with pytest.raises(ValueError, match="guidance_interval=.* must be \\[t_lo, t_hi\\] with 0 <= t_lo <= t_hi <= 1"):
        make_config(guidance_interval=interval if interval != [0, 1] else [0, 1.5])


def test_the_whole_interval_is_bit_equal_to_every_step_guidance(kit):
    every = make_policy(kit=kit, guidance_scale=1.5)
    whole = make_policy(kit=kit, guidance_scale=1.5, guidance_interval=[0.0, 1.0])
    batch = preprocess(every, raw_observation(2))
    noise = noise_for(every, 2)
    assert torch.equal(
        every.predict_action_chunk(batch, noise=noise.clone()), whole.predict_action_chunk(batch, noise=noise.clone())
    )


def test_an_empty_interval_is_the_plain_policy_and_computes_no_uncond_branch(kit):
    from .helpers import SiglipCalls

    policy = make_policy(kit=kit, guidance_scale=1.5, guidance_interval=[0.0, 0.0])
    batch = preprocess(policy, raw_observation(2))
    noise = noise_for(policy, 2)
    calls = SiglipCalls(policy)
    got = policy.predict_action_chunk(batch, noise=noise.clone())
    assert calls.rows == 2 * 2 and policy.guidance_residual_norms is None  # no background embedded
    assert torch.equal(got, kit.plain_chunk(policy, batch, noise.clone()))


@pytest.mark.parametrize("interval", [[0.5, 1.0], [0.0, 0.5], [0.25, 0.75]])
def test_a_partial_interval_equals_the_two_pass_reference(kit, interval):
    policy = make_policy(kit=kit, guidance_scale=3.0, uncond_mode="background", guidance_interval=interval)
    batch = preprocess(policy, raw_observation(2))
    uncond = dict(batch, **{FRONT: expected_uncond_front(batch, "background")})
    noise = noise_for(policy, 2)
    expected, expected_norms = kit.two_pass(policy, batch, uncond, 3.0, noise.clone())
    got = policy.predict_action_chunk(batch, noise=noise.clone())
    torch.testing.assert_close(got, expected, atol=1e-5, rtol=0)
    norms = policy.guidance_residual_norms
    guided = torch.tensor(policy.config.guided_steps())
    assert torch.isnan(norms[~guided]).all() and torch.isfinite(norms[guided]).all()
    torch.testing.assert_close(norms[guided], expected_norms[guided], atol=1e-5, rtol=1e-5)
    # Guidance on part of the steps lies between none and all of them.
    every = make_policy(kit=kit, guidance_scale=3.0)
    plain = kit.plain_chunk(policy, batch, noise.clone())
    full = every.predict_action_chunk(batch, noise=noise.clone())
    assert 1e-5 < (got - plain).abs().max() and 1e-5 < (got - full).abs().max()


def test_steps_outside_the_interval_run_the_expert_at_batch_b(kit):
    """Where the saving is: unguided steps evaluate the expert on B rows, not 2B."""
    policy = make_policy(kit=kit, guidance_scale=1.5, guidance_interval=[0.5, 1.0])
    batch = preprocess(policy, raw_observation(3))
    rows = []
    original = policy.model.tag_denoise
    policy.model.tag_denoise = lambda prefix, x_t, t: rows.append(x_t.shape[0]) or original(prefix, x_t, t)
    policy.predict_action_chunk(batch)
    assert rows == [6] * 5 + [3] * 5
    assert naming.background_key(FRONT) in batch  # the guided half still used the background
