"""Guided inference of every TAG policy type: exactness against the plain LeRobot policy and against a
naive two-pass reference built from the LeRobot policy's own prefix and denoise functions."""

import numpy as np
import pytest
import torch
from PIL import Image

from lerobot.policies.rtc.configuration_rtc import RTCConfig

from lerobot_tag import naming

from .helpers import (
    FRONT,
    WRIST,
    SiglipCalls,
    expected_uncond_front,
    make_policy,
    noise_for,
    preprocess,
    raw_observation,
)

MODES = ["background", "black", "erase", "gray_mask", "black_mask"]

# The TAG contract: these run on tests/policy/toy's fourth type too.
pytestmark = pytest.mark.contract


def test_w1_equals_the_plain_policy_exactly_and_skips_the_uncond_branch(kit):
    policy = make_policy(kit=kit, guidance_scale=1.0)
    batch = preprocess(policy, raw_observation(3))
    noise = noise_for(policy, 3)
    calls = SiglipCalls(policy)
    tag = policy.predict_action_chunk(batch, noise=noise.clone())
    assert calls.rows == 2 * 3  # two cameras, batch 3: nothing embedded for an uncond branch
    plain = kit.plain_chunk(policy, batch, noise.clone())
    assert torch.equal(tag, plain)
    assert policy.guidance_residual_norms is None


@pytest.mark.parametrize("w", [1.25, 3.0])
@pytest.mark.parametrize("mode", MODES)
def test_guided_output_equals_two_pass_reference(kit, mode, w):
    policy = make_policy(kit=kit, guidance_scale=w, uncond_mode=mode)
    batch = preprocess(policy, raw_observation(2))
    uncond_batch = dict(batch)
    uncond_batch[FRONT] = expected_uncond_front(batch, mode)  # the wrist camera stays as it is
    noise = noise_for(policy, 2)
    expected, expected_norms = kit.two_pass(policy, batch, uncond_batch, w, noise.clone())
    got = policy.predict_action_chunk(batch, noise=noise.clone())
    torch.testing.assert_close(got, expected, atol=1e-5, rtol=0)
    torch.testing.assert_close(policy.guidance_residual_norms, expected_norms, atol=1e-5, rtol=1e-5)
    # Guidance changes the chunk: the result differs from the conditional branch alone.
    plain = kit.plain_chunk(policy, batch, noise.clone())
    assert (got - plain).abs().max() > 1e-4


def test_wrist_camera_is_never_replaced(kit):
    policy = make_policy(kit=kit, guidance_scale=2.0, uncond_mode="erase")
    obs = raw_observation(2)
    batch = preprocess(policy, obs)
    noise = noise_for(policy, 2)
    reference = policy.predict_action_chunk(batch, noise=noise.clone())
    # A wrist "_erased" stream in the observation must be ignored ...
    batch_with_wrist_stream = dict(batch)
    batch_with_wrist_stream[naming.erased_key(WRIST)] = torch.zeros_like(batch[WRIST])
    assert torch.equal(policy.predict_action_chunk(batch_with_wrist_stream, noise=noise.clone()), reference)
    # ... and asking to guide the wrist camera is refused.
    with pytest.raises(ValueError, match="wrist"):
        make_policy(kit=kit, guided_cameras=["wrist"])


def test_static_background_is_embedded_once_per_episode(kit):
    policy = make_policy(kit=kit, guidance_scale=1.25, uncond_mode="background")
    obs = raw_observation(2)
    calls = SiglipCalls(policy)
    policy.predict_action_chunk(preprocess(policy, obs))
    assert calls.rows == 2 * 2 + 2  # front + wrist, plus the background once
    calls.reset()
    obs2 = raw_observation(2, seed=5)  # new frames, same episode background
    obs2[naming.background_key(FRONT)] = obs[naming.background_key(FRONT)]
    policy.predict_action_chunk(preprocess(policy, obs2))
    assert calls.rows == 2 * 2  # the background embedding came from the cache
    calls.reset()
    policy.reset()
    policy.predict_action_chunk(preprocess(policy, obs2))
    assert calls.rows == 2 * 2 + 2  # reset() clears it
    calls.reset()
    obs3 = dict(obs2)
    obs3[naming.background_key(FRONT)] = torch.rand_like(obs2[naming.background_key(FRONT)])
    policy.predict_action_chunk(preprocess(policy, obs3))
    assert calls.rows == 2 * 2 + 2  # a different background is never served from a stale cache


def test_black_is_embedded_once_for_the_whole_batch(kit):
    policy = make_policy(kit=kit, guidance_scale=1.25, uncond_mode="black")
    calls = SiglipCalls(policy)
    policy.predict_action_chunk(preprocess(policy, raw_observation(4)))
    assert calls.rows == 4 * 2 + 1
    calls.reset()
    policy.predict_action_chunk(preprocess(policy, raw_observation(4, seed=3)))
    assert calls.rows == 4 * 2


def test_background_from_configured_file_equals_the_same_image_as_observation(kit, tmp_path):
    obs = raw_observation(2)
    background = (np.random.default_rng(0).random((64, 64, 3)) * 255).astype(np.uint8)
    Image.fromarray(background).save(tmp_path / "front.png")
    as_tensor = torch.from_numpy(background).permute(2, 0, 1).float().div(255)[None].expand(2, -1, -1, -1)
    del obs[naming.background_key(FRONT)]
    policy = make_policy(kit=kit, guidance_scale=1.5, background_images={"front": str(tmp_path / "front.png")})
    noise = noise_for(policy, 2)
    from_file = policy.predict_action_chunk(preprocess(policy, obs), noise=noise.clone())
    obs_with_stream = dict(obs)
    obs_with_stream[naming.background_key(FRONT)] = as_tensor.clone()
    policy.reset()
    from_stream = policy.predict_action_chunk(preprocess(policy, obs_with_stream), noise=noise.clone())
    torch.testing.assert_close(from_file, from_stream, atol=1e-5, rtol=1e-5)


def test_missing_uncond_inputs_give_errors_that_name_the_fix(kit, tmp_path):
    obs = raw_observation(1)
    for key in [k for k in obs if naming.is_counterfactual_key(k)]:
        del obs[key]
    policy = make_policy(kit=kit, uncond_mode="background")
    with pytest.raises(ValueError, match="background_images"):
        policy.predict_action_chunk(preprocess(policy, obs))
    for mode, key in [("erase", naming.erased_key(FRONT)), ("gray_mask", naming.target_mask_key(FRONT))]:
        policy = make_policy(kit=kit, uncond_mode=mode)
        with pytest.raises(ValueError, match=key):
            policy.predict_action_chunk(preprocess(policy, obs))
    policy = make_policy(kit=kit, background_images={"front": str(tmp_path / "missing.png")})
    with pytest.raises(FileNotFoundError, match="missing.png"):
        policy.predict_action_chunk(preprocess(policy, obs))
    # black needs nothing
    assert make_policy(kit=kit, uncond_mode="black").predict_action_chunk(preprocess(policy, obs)).shape == (1, 8, 4)


def test_select_action_uses_guidance_and_queues_the_chunk(kit):
    policy = make_policy(kit=kit, guidance_scale=1.5, n_action_steps=4)
    batch = preprocess(policy, raw_observation(2))
    calls = SiglipCalls(policy)
    actions = [policy.select_action(batch) for _ in range(4)]
    assert all(a.shape == (2, 4) for a in actions)
    assert calls.calls > 0 and policy.guidance_residual_norms.shape == (10, 2)
    calls.reset()
    policy.select_action(batch)  # queue empty: a new guided chunk
    assert calls.rows == 2 * 2  # background still cached


def test_rtc_path_works_with_guidance(kit):
    rtc = RTCConfig(enabled=True, execution_horizon=4)
    policy = make_policy(kit=kit, guidance_scale=1.5, rtc_config=rtc)
    batch = preprocess(policy, raw_observation(2))
    noise = noise_for(policy, 2)
    first = policy.predict_action_chunk(batch, noise=noise.clone())
    prev = torch.nn.functional.pad(first, (0, policy.config.max_action_dim - first.shape[-1]))
    kwargs = dict(inference_delay=2, prev_chunk_left_over=prev[:, 4:], execution_horizon=4)
    with_rtc = policy.predict_action_chunk(batch, noise=noise.clone(), **kwargs)
    assert with_rtc.shape == first.shape and torch.isfinite(with_rtc).all()
    assert (with_rtc - first).abs().max() > 1e-5  # RTC's prefix guidance acted on the guided velocity
    # At w == 1 the RTC path is LeRobot's own.
    policy.config.guidance_scale = 1.0
    plain = kit.plain_chunk(policy, batch, noise.clone(), **kwargs)
    assert torch.equal(policy.predict_action_chunk(batch, noise=noise.clone(), **kwargs), plain)


def test_changing_mode_on_a_loaded_policy_takes_effect_without_stale_cache(kit):
    policy = make_policy(kit=kit, guidance_scale=1.5, uncond_mode="background")
    batch = preprocess(policy, raw_observation(2))
    noise = noise_for(policy, 2)
    policy.predict_action_chunk(batch, noise=noise.clone())  # caches the background embedding
    policy.config.uncond_mode = "black"
    uncond_batch = dict(batch)
    uncond_batch[FRONT] = expected_uncond_front(batch, "black")
    expected, _ = kit.two_pass(policy, batch, uncond_batch, 1.5, noise.clone())
    torch.testing.assert_close(policy.predict_action_chunk(batch, noise=noise.clone()), expected, atol=2e-5, rtol=1e-4)
