"""What only tag_smolvla has: equality with a separate LeRobot SmolVLAPolicy, its prefix (image markers,
padding, the state token, aloha), the offline tiny SmolVLM, LeRobot's full-size keys, its size defaults
and config checks, and training from scratch. What every TAG type shows (guidance vs the two-pass
reference, caching, checkpoints, the hub push, the CLIs) runs on it through the ``kit`` fixture."""

import copy

import pytest
import torch

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.policies.smolvla import smolvlm_with_expert
from lerobot.policies.smolvla.configuration_smolvla import SmolVLAConfig
from lerobot.policies.smolvla.modeling_smolvla import SmolVLAPolicy, VLAFlowMatching
from lerobot.policies.smolvla.smolvlm_with_expert import SmolVLMWithExpertModel

from lerobot_tag.policies.tag_smolvla.configuration_tag_smolvla import TAGSmolVLAConfig
from lerobot_tag.policies.tag_smolvla.modeling_tag_smolvla import TAGVLAFlowMatching
from lerobot_tag.policies.tag_smolvla.reference import two_pass_tag
from lerobot_tag.policies.tag_smolvla.smolvlm_config import (
    GLOBAL_IMAGE_TOKEN,
    TINY_SMOLVLA_TOKENIZER_NAME,
    TINY_SMOLVLM_NAME,
    local_smolvlm,
)

from .helpers import FRONT, expected_uncond_front, features, noise_for, raw_observation
from .smolvla_helpers import (
    NUM_STEPS,
    VisionCalls,
    make_config,
    make_policy,
    plain_smolvla,
    preprocess,
)

MODES = ["background", "black", "erase", "gray_mask", "black_mask"]
STATE = "observation.state"


# --- guided inference ------------------------------------------------------------------------------
def test_w1_equals_plain_smolvla_exactly_and_skips_the_uncond_branch():
    policy = make_policy(guidance_scale=1.0)
    batch = preprocess(policy, raw_observation(3))
    noise = noise_for(policy, 3)
    calls = VisionCalls(policy)
    policy.model.last_guidance_residual_norms = torch.ones(1)  # a stale value from an earlier guided chunk
    tag = policy.predict_action_chunk(batch, noise=noise.clone())
    assert calls.rows == 2 * 3  # two cameras, batch 3: nothing embedded for an uncond branch
    assert policy.guidance_residual_norms is None
    plain = plain_smolvla(policy)  # LeRobot's own SmolVLAPolicy, same weights
    assert torch.equal(tag, plain.predict_action_chunk(batch, noise=noise.clone()))
    assert tag.shape == (3, 8, 4)


def test_guided_prefix_with_image_tokens_padding_and_aloha_equals_the_reference():
    """The prefix built from embeddings matches LeRobot's embed_prefix with image marker tokens and
    prefix padding, and the aloha state decoding and action encoding run as in SmolVLA."""
    feats = features()
    feats[STATE] = PolicyFeature(FeatureType.STATE, (14,))
    policy = make_policy(
        guidance_scale=1.5,
        uncond_mode="black",
        add_image_special_tokens=True,
        prefix_length=64,
        adapt_to_pi_aloha=True,
        input_features=feats,
        output_features={"action": PolicyFeature(FeatureType.ACTION, (14,))},
    )
    obs = raw_observation(2)
    obs[STATE] = torch.rand(2, 14)
    batch = preprocess(policy, obs)
    uncond_batch = dict(batch)
    uncond_batch[FRONT] = expected_uncond_front(batch, "black")
    noise = noise_for(policy, 2)
    expected, expected_norms = two_pass_tag(policy, batch, uncond_batch, 1.5, noise.clone())
    state = batch[STATE].clone()
    got = policy.predict_action_chunk({**batch, STATE: batch[STATE].clone()}, noise=noise.clone())
    torch.testing.assert_close(got, expected, atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(policy.guidance_residual_norms, expected_norms, atol=1e-5, rtol=1e-5)
    # SmolVLA's _prepare_batch decoded the state first: without that decoding the chunk differs.
    policy.config.adapt_to_pi_aloha = False
    undecoded, _ = two_pass_tag(policy, batch, uncond_batch, 1.5, noise.clone())
    policy.config.adapt_to_pi_aloha = True
    assert (SmolVLAPolicy._pi_aloha_encode_actions(policy, undecoded) - got).abs().max() > 1e-4
    assert torch.equal(batch[STATE], state)  # the reference decoded a copy


@pytest.mark.parametrize("special_tokens,prefix_length", [(False, -1), (True, 64)])
def test_prefix_from_embeddings_is_lerobots_embed_prefix(special_tokens, prefix_length):
    policy = make_policy(add_image_special_tokens=special_tokens, prefix_length=prefix_length)
    batch = preprocess(policy, raw_observation(2))
    images, img_masks = policy.prepare_images(batch)
    img_masks[1] = torch.tensor([True, False])  # a padded camera in the second sample
    tokens, masks = batch["observation.language.tokens"], batch["observation.language.attention_mask"]
    state = policy.prepare_state(batch)
    model = policy.model
    ours = model.embed_prefix_from_image_embeddings(model.embed_images(images), img_masks, tokens, masks, state)
    theirs = VLAFlowMatching.embed_prefix(model, images, img_masks, tokens, masks, state=state)
    assert all(torch.equal(a, b) for a, b in zip(ours, theirs, strict=True))
    assert ours[0].shape[1] == (64 if prefix_length > 0 else 2 * 16 + tokens.shape[1] + 1)


# --- the model ------------------------------------------------------------------------------------
def test_tiny_model_is_lerobots_smolvla_built_offline():
    policy = make_policy()
    vlm = policy.model.vlm_with_expert
    assert type(vlm) is SmolVLMWithExpertModel  # LeRobot's class, not a copy
    assert smolvlm_with_expert.AutoConfig.__name__ == "AutoConfig"  # the hub answers were scoped
    assert vlm.processor.tokenizer.global_image_token_id == vlm.processor.tokenizer.convert_tokens_to_ids(
        GLOBAL_IMAGE_TOKEN
    )
    tokens = preprocess(policy, raw_observation(1))["observation.language.tokens"]
    assert tokens.max() < vlm.get_vlm_model().text_model.get_input_embeddings().num_embeddings
    emb = policy.model.embed_images(policy.prepare_images(preprocess(policy, raw_observation(1)))[0])
    assert [e.shape for e in emb] == [torch.Size([1, 16, 192])] * 2  # 16 tokens per camera, 192 wide
    assert len(vlm.get_vlm_model().text_model.layers) == vlm.num_expert_layers == 4
    # LeRobot's SmolVLAPolicy takes these weights strictly (same keys and shapes).
    plain_smolvla(policy)
    copied = copy.deepcopy(policy)  # e.g. for an EMA copy: the local processor copies too
    assert copied.model.vlm_with_expert.processor.tokenizer.global_image_token_id == (
        vlm.processor.tokenizer.global_image_token_id
    )


def test_full_size_has_exactly_lerobot_smolvla_parameters(monkeypatch):
    """So ``lerobot/smolvla_base`` loads strictly into tag_smolvla. The hub calls of both builds are
    answered by a SmolVLM2-500M-shaped config (checked on the meta device: no memory)."""
    from transformers import SmolVLMConfig

    answered = []
    vlm_config = SmolVLMConfig(
        text_config=dict(
            model_type="llama",
            hidden_size=960,
            intermediate_size=2560,
            num_hidden_layers=32,
            num_attention_heads=15,
            num_key_value_heads=5,
            head_dim=64,
            vocab_size=49280,
            rms_norm_eps=1e-5,
            max_position_embeddings=8192,
        ),
        vision_config=dict(
            hidden_size=768,
            intermediate_size=3072,
            num_hidden_layers=12,
            num_attention_heads=12,
            image_size=512,
            patch_size=16,
        ),
        scale_factor=4,
        image_token_id=49190,
        vocab_size=49280,
    )

    class Tokenizer:
        fake_image_token_id, global_image_token_id = 49189, 49152

    class Processor:
        tokenizer = Tokenizer()

    class HubConfig:
        @staticmethod
        def from_pretrained(name, **kwargs):
            answered.append(name)
            return vlm_config

    class HubProcessor:
        @staticmethod
        def from_pretrained(name, **kwargs):
            return Processor()

    monkeypatch.setattr(smolvlm_with_expert, "AutoConfig", HubConfig)
    monkeypatch.setattr(smolvlm_with_expert, "AutoProcessor", HubProcessor)
    config = TAGSmolVLAConfig(device="cpu")
    assert (config.freeze_vision_encoder, config.train_expert_only, config.resize_imgs_with_padding) == (
        True,
        True,
        (512, 512),
    )
    assert config.resolved_tokenizer_name == config.vlm_model_name == "HuggingFaceTB/SmolVLM2-500M-Video-Instruct"
    with torch.device("meta"):
        ours = TAGVLAFlowMatching(config).state_dict()
        theirs = VLAFlowMatching(SmolVLAConfig(device="cpu")).state_dict()
    assert answered == [config.vlm_model_name] * 2
    assert ours.keys() == theirs.keys()
    assert all(ours[k].shape == theirs[k].shape for k in ours)
    assert 4.4e8 < sum(v.numel() for v in ours.values()) < 4.6e8  # SmolVLA's 450M


# --- config ---------------------------------------------------------------------------------------
def test_tiny_defaults_train_from_scratch_and_explicit_values_are_kept():
    tiny = make_config()
    assert (tiny.freeze_vision_encoder, tiny.train_expert_only, tiny.load_vlm_weights) == (False, False, False)
    assert (tiny.resize_imgs_with_padding, tiny.tokenizer_max_length, tiny.num_vlm_layers) == ((64, 64), 16, 4)
    assert tiny.vlm_model_name == TINY_SMOLVLM_NAME and tiny.resolved_tokenizer_name == TINY_SMOLVLA_TOKENIZER_NAME
    assert tiny.denoising_steps == tiny.num_steps == NUM_STEPS
    chosen = make_config(
        resize_imgs_with_padding=(48, 48),
        tokenizer_max_length=24,
        num_vlm_layers=2,
        train_expert_only=False,
        tokenizer_name="my/tokenizer",
    )
    assert (chosen.resize_imgs_with_padding, chosen.tokenizer_max_length, chosen.num_vlm_layers) == ((48, 48), 24, 2)
    assert chosen.resolved_tokenizer_name == "my/tokenizer"


def test_tiny_keeps_an_explicit_smolvla_default_even_where_its_own_differs():
    """Freezing a tiny model's vision encoder, or SmolVLA's 48 tokens, must be choosable."""
    chosen = make_config(freeze_vision_encoder=True, train_expert_only=True, tokenizer_max_length=48)
    assert (chosen.freeze_vision_encoder, chosen.train_expert_only, chosen.tokenizer_max_length) == (True, True, 48)
    assert chosen.num_vlm_layers == 4  # left unset: the tiny VLM's depth


def test_bad_config_values_raise_clear_errors():
    with pytest.raises(ValueError, match="LeRobot SmolVLA bug.*num_expert_layers=-1"):
        make_config(num_expert_layers=2)  # 4 VLM layers
    with pytest.raises(ValueError, match="must divide"):
        make_config(num_expert_layers=3)
    with pytest.raises(ValueError, match="LeRobot SmolVLA bug"):
        TAGSmolVLAConfig(num_expert_layers=8)  # the full size: 16 VLM layers
    assert make_config(num_expert_layers=4).num_expert_layers == 4  # as many as the VLM: fine
    with pytest.raises(ValueError, match="Unknown model_size"):
        make_config(model_size="huge")
    with pytest.raises(ValueError, match="load_vlm_weights"):
        make_config(load_vlm_weights=True)
    with pytest.raises(ValueError, match="vlm_model_name"):
        make_config(vlm_model_name="HuggingFaceTB/SmolVLM2-256M-Video-Instruct")
    with pytest.raises(ValueError, match="square"):
        make_config(resize_imgs_with_padding=(64, 48))
    with pytest.raises(ValueError, match="multiple of 16"):
        make_config(resize_imgs_with_padding=(40, 40))
    with pytest.raises(ValueError, match="guidance_scale"):
        make_config(guidance_scale=-1.0)
    with pytest.raises(ValueError, match="uncond_mode"):
        make_config(uncond_mode="white")


def test_the_refused_expert_layers_do_crash_lerobots_smolvla():
    """Why num_expert_layers < num_vlm_layers is refused: LeRobot's own module fails with it (if this
    test fails, LeRobot fixed the bug and the refusal can go)."""
    config = make_config()
    plain_config = SmolVLAConfig(
        **{
            **{
                k: getattr(config, k)
                for k in (
                    "vlm_model_name",
                    "num_vlm_layers",
                    "resize_imgs_with_padding",
                    "chunk_size",
                    "n_action_steps",
                )
            },
            "num_expert_layers": 2,
            "freeze_vision_encoder": False,
            "train_expert_only": False,
            "device": "cpu",
        }
    )
    with local_smolvlm(config):
        model = VLAFlowMatching(plain_config)
    images = [torch.zeros(1, 3, 64, 64)]
    tokens = torch.ones(1, 4, dtype=torch.long)
    with pytest.raises(RuntimeError, match="shapes cannot be multiplied"):
        model.sample_actions(images, [torch.ones(1, dtype=torch.bool)], tokens, tokens.bool(), torch.zeros(1, 32))


# --- training -------------------------------------------------------------------------------------
def test_tiny_model_trains_the_vision_encoder_and_the_vlm():
    policy = make_policy(counterfactual_prob=0.5)
    obs = raw_observation(4)
    obs["action"] = torch.randn(4, 8, 4)
    batch = preprocess(policy, obs)
    policy.train()
    loss, _ = policy.forward(batch)
    assert torch.isfinite(loss) and loss.item() > 0
    loss.backward()
    vlm = policy.model.vlm_with_expert.get_vlm_model()

    def grad_norm(module):
        return sum(p.grad.abs().sum().item() for p in module.parameters() if p.grad is not None)

    assert grad_norm(vlm.vision_model) > 0  # not frozen (SmolVLA's fine-tuning default freezes it)
    assert grad_norm(vlm.connector) > 0
    assert grad_norm(vlm.text_model.layers[0]) > 0  # the VLM trains too, not only the expert
    assert grad_norm(policy.model.vlm_with_expert.lm_expert) > 0
    assert vlm.vision_model.training  # not kept in eval mode either
