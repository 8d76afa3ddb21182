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


# --- round two: the inputs that passed silently, and the messages that name the fix -------------------
@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
@pytest.mark.parametrize("w", [1.0, 1.5])
def test_a_nan_or_inf_state_is_named_not_turned_into_actions(kit, bad, w):
    # pi05's processor writes the state into its prompt as bins before the policy sees the batch: the
    # policy still refuses, as the state is in the batch beside the prompt.
    policy = make_policy(kit=kit, guidance_scale=w)
    obs = raw_observation(2)
    obs["observation.state"][1, 2] = bad
    batch = preprocess(policy, obs)
    with pytest.raises(ValueError, match="observation.state holds 1 NaN or Inf.*where this state comes from"):
        policy.predict_action_chunk(batch)
    with pytest.raises(ValueError, match="observation.state holds 1 NaN or Inf"):
        policy.select_action(batch)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("guidance_scale", -1.0, "guidance_scale=-1.0 is negative"),
        ("guidance_scale", float("nan"), "guidance_scale must be a finite number"),
        ("guidance_interval", [0.8, 0.2], r"guidance_interval=\[0.8, 0.2\] must be \[t_lo, t_hi\]"),
        ("uncond_mode", "backgroud", "Unknown uncond_mode 'backgroud'"),
    ],
)
def test_guidance_settings_changed_on_a_live_policy_are_checked_where_they_are_used(kit, field, value, message):
    policy = make_policy(kit=kit, guidance_scale=1.5)
    batch = preprocess(policy, raw_observation(1))
    setattr(policy.config, field, value)  # a sweep, the attention tool, a user's script
    with pytest.raises(ValueError, match=message):
        policy.predict_action_chunk(batch)
    with pytest.raises(ValueError, match=message):
        policy.select_action(batch)


@pytest.mark.parametrize("shape", ["gray", "rgba", "channels_last"])
def test_a_camera_of_the_wrong_layout_names_the_key_the_shape_and_the_fix(kit, shape):
    policy = make_policy(kit=kit, guidance_scale=1.5)
    batch = preprocess(policy, raw_observation(2))
    front = batch[FRONT]
    batch[FRONT] = {
        "gray": front[:, :1],
        "rgba": torch.cat([front, torch.ones_like(front[:, :1])], dim=1),
        "channels_last": front.permute(0, 2, 3, 1),
    }[shape]
    fix = "permute it to" if shape == "channels_last" else "Convert it to RGB"
    with pytest.raises(ValueError, match=rf"{FRONT} has shape .*must be \(B, 3, H, W\).*{fix}"):
        policy.predict_action_chunk(batch)


def test_frames_of_another_size_than_trained_are_warned_about_once(kit, caplog):
    policy = make_policy(kit=kit, guidance_scale=1.5)
    obs = raw_observation(2)
    for key in [k for k in obs if k.startswith("observation.images.")]:
        obs[key] = torch.nn.functional.interpolate(obs[key], size=(96, 96), mode="nearest")
    batch = preprocess(policy, obs)
    with caplog.at_level("WARNING", logger="lerobot_tag.guidance.inputs"):
        policy.predict_action_chunk(batch)
        policy.predict_action_chunk(batch)
    warned = [r.getMessage() for r in caplog.records if "trained on" in r.getMessage()]
    assert sorted(w.split(" ")[0] for w in warned) == sorted([FRONT, WRIST])  # once per camera, not per call
    assert "is 96x96, but this policy was trained on 64x64 frames" in warned[0]
    assert "--env.image_size=64" in warned[0]


def test_erase_without_the_stream_names_the_env_flag(kit):
    policy = make_policy(kit=kit, guidance_scale=1.5, uncond_mode="erase")
    obs = raw_observation(1)
    del obs[naming.erased_key(FRONT)]
    with pytest.raises(ValueError, match=r"render it with --env.erased=true"):
        policy.predict_action_chunk(preprocess(policy, obs))


def test_a_training_output_folder_as_policy_path_points_at_its_checkpoint(kit, tmp_path):
    saved = tmp_path / "outputs/train/run/checkpoints/last/pretrained_model"
    make_policy(kit=kit).save_pretrained(saved)
    with pytest.raises(FileNotFoundError, match=f"training output folder.*--policy.path={saved}"):
        kit.policy_cls.from_pretrained(tmp_path / "outputs/train/run")
    assert isinstance(kit.policy_cls.from_pretrained(saved), kit.policy_cls)


def test_a_bad_config_value_is_logged_with_its_reason(kit, caplog):
    with caplog.at_level("ERROR", logger="lerobot_tag.guidance.config"), pytest.raises(ValueError):
        kit.config_cls(uncond_mode="backgroud")
    assert f"invalid {kit.config_cls.__name__}: Unknown uncond_mode 'backgroud'" in caplog.text


def test_lerobot_train_shows_why_a_tag_field_is_refused():
    # LeRobot's parser alone prints "Couldn't instantiate class TAGPI0Config using the given arguments".
    import os
    import subprocess
    import sys
    from pathlib import Path

    train = str(Path(sys.executable).with_name("lerobot-train"))
    cmd = [train, "--policy.type=tag_pi0", "--policy.uncond_mode=backgroud", "--dataset.repo_id=x"]
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    assert result.returncode != 0
    assert "invalid TAGPI0Config: Unknown uncond_mode 'backgroud'; choose one of ['background'" in result.stderr


def test_a_bad_field_in_a_checkpoints_config_shows_its_reason(kit, tmp_path, caplog):
    import json

    make_policy(kit=kit).save_pretrained(tmp_path)
    config = json.loads((tmp_path / "config.json").read_text())
    (tmp_path / "config.json").write_text(json.dumps({**config, "guidance_scale": -2.0}))
    with caplog.at_level("ERROR", logger="lerobot_tag.guidance.config"), pytest.raises(Exception):  # noqa: B017
        kit.policy_cls.from_pretrained(tmp_path)  # draccus: ParsingError("Couldn't instantiate class ...")
    assert f"invalid {kit.config_cls.__name__}: guidance_scale=-2.0 is negative" in caplog.text
