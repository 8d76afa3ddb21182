"""Config validation, CLI parsing and feature filtering of tag_pi0."""

import draccus
import pytest

from lerobot.policies.pi0.configuration_pi0 import PI0Config

from lerobot_tag.policies.tag_pi0.configuration_tag_pi0 import TAGPI0Config

from .helpers import FRONT, WRIST, make_config


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"uncond_mode": "blurry"}, "Unknown uncond_mode 'blurry'"),
        ({"guidance_scale": -1.0}, "negative"),
        ({"guidance_scale": float("nan")}, "finite"),
        ({"counterfactual_prob": 1.5}, r"must be in \[0, 1\]"),
        ({"model_size": "huge"}, "Unknown model_size 'huge'"),
        ({"guided_cameras": ["wrist"]}, "wrist cameras"),
        ({"guided_cameras": ["top"]}, "not cameras of this policy"),
        ({"background_images": {"wrist": "/x.png"}}, "guided .non-wrist. cameras"),
        ({"image_resolution": (72, 72)}, "multiple of the patch size"),
    ],
)
def test_bad_values_raise_clear_errors(overrides, message):
    with pytest.raises(ValueError, match=message):
        make_config(**overrides).validate_features()


def test_defaults_follow_the_paper_and_streams_are_not_cameras():
    cfg = make_config()
    assert (cfg.guidance_scale, cfg.uncond_mode, cfg.counterfactual_prob) == (1.25, "background", 0.1)
    assert list(cfg.image_features) == [FRONT, WRIST]
    assert cfg.guided_camera_keys == [FRONT]
    assert cfg.image_resolution == (64, 64) and cfg.tokenizer_max_length == 16  # the tiny size's own


def test_cli_fields_parse_with_draccus():
    cfg = draccus.parse(
        TAGPI0Config,
        args=["--guidance_scale=1.5", "--uncond_mode=black", "--counterfactual_prob=0.2", "--model_size=tiny",
              "--guided_cameras=[front]", "--device=cpu"],
    )
    assert (cfg.guidance_scale, cfg.uncond_mode, cfg.counterfactual_prob, cfg.guided_cameras) == (
        1.5, "black", 0.2, ["front"]
    )


def test_pi0_config_converts_with_every_field():
    pi0 = PI0Config(chunk_size=20, n_action_steps=10, num_inference_steps=5, device="cpu", tokenizer_max_length=32)
    tag = TAGPI0Config.from_pi0_config(pi0)
    assert tag.type == "tag_pi0" and tag.model_size == "full"
    for name in ("chunk_size", "n_action_steps", "num_inference_steps", "paligemma_variant", "tokenizer_max_length"):
        assert getattr(tag, name) == getattr(pi0, name)


def test_streams_are_not_policy_inputs_so_env_streams_may_differ_from_the_dataset():
    from lerobot.policies.utils import validate_visual_features_consistency

    from .helpers import features

    cfg = make_config()
    cfg.validate_features()
    assert set(cfg.input_features) == {FRONT, WRIST, "observation.state"}
    # trained on a dataset with `_erased`, evaluated in an env that renders `_background`:
    env_features = {k: v for k, v in features().items() if not k.endswith("_erased")}
    validate_visual_features_consistency(cfg, env_features)
