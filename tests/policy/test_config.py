"""Config validation, CLI parsing and feature filtering of the TAG policy types."""

import draccus
import pytest

from lerobot.configs import PreTrainedConfig
from lerobot.policies.pi0.configuration_pi0 import PI0Config

from lerobot_tag.policies.tag_pi0.configuration_tag_pi0 import TAGPI0Config

from .helpers import FRONT, KITS, PALIGEMMA_KITS, PI0, PI05, WRIST, make_config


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
    ],
)
def test_bad_values_raise_clear_errors(kit, overrides, message):
    with pytest.raises(ValueError, match=message):
        make_config(kit, **overrides).validate_features()


@pytest.mark.parametrize("kit", PALIGEMMA_KITS, ids=lambda k: k.type)
def test_an_image_size_off_the_patch_grid_is_refused(kit):
    with pytest.raises(ValueError, match="multiple of the patch size"):
        make_config(kit, image_resolution=(72, 72))


def test_an_unknown_mode_set_on_a_live_config_fails_as_at_construction(kit):
    cfg = make_config(kit)
    cfg.uncond_mode = "blurry"  # a sweep over modes on a loaded policy
    with pytest.raises(ValueError, match="Unknown uncond_mode 'blurry'"):
        _ = cfg.uncond


def test_defaults_follow_the_paper_and_streams_are_not_cameras(kit):
    cfg = make_config(kit)
    assert (cfg.guidance_scale, cfg.uncond_mode, cfg.counterfactual_prob) == (1.25, "background", 0.1)
    assert list(cfg.image_features) == [FRONT, WRIST]
    assert cfg.guided_camera_keys == [FRONT]


def test_tiny_sizes_choose_their_own_resolution_and_prompt_length():
    assert make_config(PI0).image_resolution == (64, 64) and make_config(PI0).tokenizer_max_length == 16
    # pi05's prompt also carries "State: <one bin per dim>;\nAction:"
    assert make_config(PI05).image_resolution == (64, 64) and make_config(PI05).tokenizer_max_length == 32
    assert make_config(PI05, tokenizer_max_length=48).tokenizer_max_length == 48  # an explicit choice stays


@pytest.mark.parametrize("kit", PALIGEMMA_KITS, ids=lambda k: k.type)
def test_a_small_size_keeps_an_explicit_base_default_from_the_cli_and_on_reload(kit, tmp_path):
    """A tiny model at pi0's own 224 px and 48 tokens: the size fills in only fields left unset."""
    cfg = draccus.parse(
        kit.config_cls,
        args=["--model_size=tiny", "--image_resolution=[224,224]", "--tokenizer_max_length=48", "--device=cpu"],
    )
    assert (tuple(cfg.image_resolution), cfg.tokenizer_max_length) == ((224, 224), 48)
    cfg._save_pretrained(tmp_path)
    reloaded = PreTrainedConfig.from_pretrained(tmp_path)
    assert (type(reloaded), tuple(reloaded.image_resolution), reloaded.tokenizer_max_length) == (
        kit.config_cls,
        (224, 224),
        48,
    )
    assert kit.config_cls(device="cpu").image_resolution == (224, 224)  # the full size: the base's defaults
    assert kit.config_cls(device="cpu").tokenizer_max_length == kit.base_config_cls.tokenizer_max_length


@pytest.mark.parametrize("config_cls", [k.config_cls for k in KITS.values()], ids=list(KITS))
def test_cli_fields_parse_with_draccus(config_cls):
    cfg = draccus.parse(
        config_cls,
        args=[
            "--guidance_scale=1.5",
            "--uncond_mode=black",
            "--counterfactual_prob=0.2",
            "--model_size=tiny",
            "--guided_cameras=[front]",
            "--device=cpu",
            "--guidance_interval=[0.5,1.0]",
        ],
    )
    assert (cfg.guidance_scale, cfg.uncond_mode, cfg.counterfactual_prob, cfg.guided_cameras) == (
        1.5,
        "black",
        0.2,
        ["front"],
    )
    assert cfg.guidance_interval == [0.5, 1.0]


def test_pi0_config_converts_with_every_field():
    pi0 = PI0Config(chunk_size=20, n_action_steps=10, num_inference_steps=5, device="cpu", tokenizer_max_length=32)
    tag = TAGPI0Config.from_pi0_config(pi0)
    assert tag.type == "tag_pi0" and tag.model_size == "full"
    for name in ("chunk_size", "n_action_steps", "num_inference_steps", "paligemma_variant", "tokenizer_max_length"):
        assert getattr(tag, name) == getattr(pi0, name)


def test_streams_are_not_policy_inputs_so_env_streams_may_differ_from_the_dataset(kit):
    from lerobot.policies.utils import validate_visual_features_consistency

    from .helpers import features

    cfg = make_config(kit)
    cfg.validate_features()
    assert set(cfg.input_features) == {FRONT, WRIST, "observation.state"}
    # trained on a dataset with `_erased`, evaluated in an env that renders `_background`:
    env_features = {k: v for k, v in features().items() if not k.endswith("_erased")}
    validate_visual_features_consistency(cfg, env_features)
