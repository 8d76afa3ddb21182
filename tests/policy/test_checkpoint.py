"""Checkpoints of every TAG type: round trip, plain base checkpoints, strict loading, the hub push path."""

import json
import logging
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file, save_file

from lerobot.configs.default import DatasetConfig
from lerobot.configs.train import TrainPipelineConfig
from lerobot.policies.factory import get_policy_class, make_pre_post_processors
from lerobot.policies.pi0.configuration_pi0 import PI0Config
from lerobot.policies.pi0.modeling_pi0 import PI0Pytorch
from lerobot.policies.pi05.configuration_pi05 import PI05Config
from lerobot.policies.pi05.modeling_pi05 import PI05Pytorch

from lerobot_tag.policies.tag_pi0.configuration_tag_pi0 import TAGPI0Config
from lerobot_tag.policies.tag_pi0.modeling_tag_pi0 import TAGPI0Pytorch
from lerobot_tag.policies.tag_pi05.configuration_tag_pi05 import TAGPI05Config
from lerobot_tag.policies.tag_pi05.modeling_tag_pi05 import TAGPI05Pytorch

from .helpers import PALIGEMMA_KITS, make_config, make_policy, noise_for, raw_observation, write_base_checkpoint


def assert_same_weights(a, b, skip=()):
    sa, sb = a.state_dict(), b.state_dict()
    assert sa.keys() == sb.keys()
    for k in sa:
        if not any(s in k for s in skip):
            assert torch.equal(sa[k], sb[k]), k


@pytest.mark.contract
def test_save_and_load_round_trip_with_processors(kit, tmp_path):
    policy = make_policy(seed=3, kit=kit, guidance_scale=1.5, uncond_mode="black")
    pre, post = kit.make_processors(policy.config)
    policy.save_pretrained(tmp_path)
    pre.save_pretrained(tmp_path)
    post.save_pretrained(tmp_path)
    assert json.loads((tmp_path / "config.json").read_text())["type"] == kit.type

    cls = get_policy_class(kit.type)
    assert cls is kit.policy_cls
    loaded = cls.from_pretrained(tmp_path)
    assert isinstance(loaded.config, kit.config_cls)
    assert (loaded.config.guidance_scale, loaded.config.uncond_mode, loaded.config.model_size) == (1.5, "black", "tiny")
    assert_same_weights(policy, loaded)

    pre2, _ = make_pre_post_processors(loaded.config, pretrained_path=str(tmp_path))
    obs = raw_observation(2)
    b1, b2 = pre(dict(obs)), pre2(dict(obs))
    assert torch.equal(b1["observation.language.tokens"], b2["observation.language.tokens"])
    noise = noise_for(policy, 2)
    assert torch.equal(
        policy.predict_action_chunk(b1, noise=noise.clone()), loaded.predict_action_chunk(b2, noise=noise.clone())
    )


@pytest.mark.parametrize("kit", PALIGEMMA_KITS, ids=lambda k: k.type)
def test_loading_prints_no_patch_embedding_noise_but_keeps_other_warnings(kit, tmp_path, caplog):
    """LeRobot's pi0/pi05 key fixer warns for every patch_embedding key and keeps it; the strict load
    after it is the real check, so that line is dropped, and only that line."""
    make_policy(seed=0, kit=kit).save_pretrained(tmp_path)
    with caplog.at_level("WARNING"):
        kit.policy_cls.from_pretrained(tmp_path)
        logging.warning("Vision embedding key might need handling: outside the loader")
    messages = [r.getMessage() for r in caplog.records]
    assert messages == ["Vision embedding key might need handling: outside the loader"], messages


def test_missing_weights_is_an_error_not_random_weights(kit, tmp_path):
    make_config(kit)._save_pretrained(tmp_path)
    with pytest.raises(FileNotFoundError, match="model.safetensors"):
        kit.policy_cls.from_pretrained(tmp_path)


def test_plain_base_checkpoint_loads_with_weights_unchanged(kit, tmp_path):
    source = make_policy(seed=7, kit=kit)
    write_base_checkpoint(source, tmp_path, kit)
    assert json.loads((tmp_path / "config.json").read_text())["type"] == kit.type.removeprefix("tag_")
    loaded = kit.policy_cls.from_pretrained(tmp_path, config=make_config(kit, guidance_scale=1.25))
    assert_same_weights(source, loaded)


@pytest.mark.parametrize("kit", PALIGEMMA_KITS, ids=lambda k: k.type)
def test_openpi_named_checkpoint_loads_with_weights_unchanged(kit, tmp_path):
    """openpi conversions of pi0 / pi05 (older names, no lm heads) go through the base's key fixer."""
    source = make_policy(seed=7, kit=kit)
    write_base_checkpoint(source, tmp_path, kit, openpi_keys=True)
    loaded = kit.policy_cls.from_pretrained(tmp_path, config=make_config(kit))
    assert_same_weights(source, loaded, skip=("lm_head",))


def test_base_config_converts_with_every_field(kit):
    base = kit.base_config_cls(chunk_size=20, n_action_steps=10, device="cpu", tokenizer_max_length=32)
    tag = kit.config_cls.from_base_config(base)
    assert tag.type == kit.type and tag.model_size == "full"
    for name in ("chunk_size", "n_action_steps", "tokenizer_max_length", "optimizer_lr"):
        assert getattr(tag, name) == getattr(base, name)


def test_incomplete_checkpoint_is_refused_with_the_keys_named(kit, tmp_path):
    source = make_policy(kit=kit)
    source.save_pretrained(tmp_path)
    state = load_file(str(tmp_path / "model.safetensors"))
    dropped = "model.action_out_proj.weight"
    del state[dropped]
    save_file(state, str(tmp_path / "model.safetensors"))
    with pytest.raises(ValueError, match=dropped):
        kit.policy_cls.from_pretrained(tmp_path)


@pytest.mark.parametrize(
    "ours_cls, ours_cfg, theirs_cls, theirs_cfg",
    [(TAGPI0Pytorch, TAGPI0Config, PI0Pytorch, PI0Config), (TAGPI05Pytorch, TAGPI05Config, PI05Pytorch, PI05Config)],
    ids=["tag_pi0", "tag_pi05"],
)
def test_full_size_has_exactly_lerobot_parameters(ours_cls, ours_cfg, theirs_cls, theirs_cfg):
    """So ``lerobot/pi0_base`` / ``lerobot/pi05_base`` load strictly (checked on the meta device: no memory)."""
    with torch.device("meta"):
        ours = ours_cls(ours_cfg(device="cpu")).state_dict()
        theirs = theirs_cls(theirs_cfg(device="cpu")).state_dict()
    assert ours.keys() == theirs.keys()
    assert all(ours[k].shape == theirs[k].shape for k in ours)


def test_push_to_hub_goes_through_lerobot_with_a_tag_model_card(kit, tmp_path, monkeypatch):
    from lerobot.policies import pretrained

    uploaded = {}

    class FakeRepo:
        repo_id = "me/tag-test"

    class FakeApi:
        def create_repo(self, repo_id, private=None, exist_ok=False):
            uploaded["create"] = repo_id
            return FakeRepo()

        def upload_folder(self, repo_id, repo_type, folder_path, **kwargs):
            folder = Path(folder_path)
            uploaded["files"] = sorted(p.name for p in folder.iterdir())
            uploaded["readme"] = (folder / "README.md").read_text()
            uploaded["config"] = json.loads((folder / "config.json").read_text())

            class Info:
                class repo_url:
                    url = "https://example.invalid/me/tag-test"

            return Info()

    monkeypatch.setattr(pretrained, "HfApi", FakeApi)
    # ModelCard.validate posts the card's YAML to the hub: intercept it too.
    monkeypatch.setattr(pretrained.ModelCard, "validate", lambda self, *a, **k: uploaded.setdefault("validated", True))
    policy = make_policy(kit=kit, repo_id="me/tag-test", guidance_scale=1.5, uncond_mode="black")
    cfg = TrainPipelineConfig(dataset=DatasetConfig(repo_id="me/data"), policy=policy.config, output_dir=tmp_path)
    policy.push_model_to_hub(cfg)
    assert uploaded["create"] == "me/tag-test" and uploaded["validated"]
    assert {"model.safetensors", "config.json", "README.md", "train_config.json"} <= set(uploaded["files"])
    assert uploaded["config"]["type"] == kit.type
    readme = uploaded["readme"]
    assert "Target-Agnostic Guidance" in readme and "| guidance_scale (w) | 1.5 |" in readme
    assert "| uncond_mode | black |" in readme and f"`{kit.type}` policy" in readme
