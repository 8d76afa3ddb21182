"""Bad input to any TAG type fails with an error that names the problem, never as NaN or random actions."""

import pytest
import torch

from lerobot_tag import naming

from .helpers import CHUNK, FRONT, WRIST, make_policy, preprocess, raw_observation


@pytest.mark.parametrize("key", [FRONT, WRIST, naming.background_key(FRONT), naming.target_mask_key(FRONT)])
@pytest.mark.parametrize("w", [1.0, 1.5])
def test_nan_or_inf_in_a_camera_or_stream_is_named(kit, key, w):
    policy = make_policy(kit=kit, guidance_scale=w, uncond_mode="gray_mask" if "mask" in key else "background")
    batch = preprocess(policy, raw_observation(2))
    batch[key] = batch[key].clone()
    batch[key][1, 0, 5, 5] = float("nan") if "mask" not in key else float("inf")
    with pytest.raises(ValueError, match=f"{key} holds 1 NaN or Inf"):
        policy.predict_action_chunk(batch)
    with pytest.raises(ValueError, match=f"{key} holds 1 NaN or Inf"):
        policy.select_action(batch)


def test_a_stream_with_the_wrong_channel_count_is_named(kit):
    policy = make_policy(kit=kit, guidance_scale=1.5, uncond_mode="erase")
    batch = preprocess(policy, raw_observation(2))
    erased = naming.erased_key(FRONT)
    batch[erased] = batch[erased][:, :1]  # a grayscale erased frame
    with pytest.raises(ValueError, match=f"{erased} has 1 channels; {FRONT} has 3"):
        policy.predict_action_chunk(batch)
    # A one-channel target mask is fine: it is read through its channel maximum.
    policy.config.uncond_mode = "gray_mask"
    mask = naming.target_mask_key(FRONT)
    one = dict(batch, **{mask: batch[mask][:, :1]})
    assert torch.equal(
        policy.predict_action_chunk(one, noise=torch.zeros(2, CHUNK, 32)),
        policy.predict_action_chunk(batch, noise=torch.zeros(2, CHUNK, 32)),
    )


def test_an_unknown_mode_set_on_a_live_policy_fails_as_at_construction(kit):
    policy = make_policy(kit=kit, guidance_scale=1.5)
    batch = preprocess(policy, raw_observation(1))
    policy.config.uncond_mode = "blurry"  # a sweep over modes on a loaded policy
    with pytest.raises(ValueError, match=r"Unknown uncond_mode 'blurry'; choose one of \['background'"):
        policy.predict_action_chunk(batch)


@pytest.mark.parametrize("damage", ["empty", "truncated"])
def test_an_empty_or_truncated_weights_file_is_named(kit, tmp_path, damage):
    make_policy(kit=kit).save_pretrained(tmp_path)
    weights = tmp_path / "model.safetensors"
    data = weights.read_bytes()
    weights.write_bytes(b"" if damage == "empty" else data[: len(data) // 2])
    with pytest.raises(ValueError, match=f"{weights} is not a readable safetensors file.*empty or truncated"):
        kit.policy_cls.from_pretrained(tmp_path)


def test_the_swap_guard_names_both_causes(kit):
    policy = make_policy(kit=kit).train()
    batch = preprocess(policy, raw_observation(2))  # inference-style: no action, so no swap ran
    batch["action"] = torch.zeros(2, CHUNK, 4)
    with pytest.raises(
        ValueError,
        match=f"either no {kit.type} preprocessor ran on it, or the preprocessor came "
        "from a checkpoint without the step",
    ):
        policy.forward(batch)


def test_a_nan_camera_in_training_is_named_before_the_loss(kit):
    policy = make_policy(kit=kit, counterfactual_prob=0.0).train()
    obs = raw_observation(2)
    obs["action"] = torch.zeros(2, CHUNK, 4)
    obs[WRIST][0, 1, 2, 3] = float("nan")
    pre, _ = kit.make_processors(policy.config)
    with pytest.raises(ValueError, match=f"{WRIST} holds 1 NaN or Inf"):
        policy.forward(pre(obs))
