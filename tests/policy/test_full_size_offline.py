"""Full size with no network: the tokenizer stand-ins, the local SmolVLM2-500M config and the FLOP floor of
benchmarks/full_size.py (cheap checks for CI; the full-size runs themselves are tests/policy/test_full_size.py,
off by default)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest
import torch

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.policies.pi0.configuration_pi0 import PI0Config
from lerobot.policies.pi0.processor_pi0 import make_pi0_pre_post_processors
from lerobot.policies.smolvla import smolvlm_with_expert
from lerobot.policies.smolvla.configuration_smolvla import SmolVLAConfig
from lerobot.policies.smolvla.modeling_smolvla import VLAFlowMatching
from lerobot.processor import tokenizer_processor

from lerobot_tag.policies.common.tokenizer import (
    OFFLINE_PALIGEMMA_TOKENIZER_NAME,
    PALIGEMMA_VOCABULARY_SIZE,
    load_tokenizer,
    register_word_tokenizer,
    standing_in_for,
)
from lerobot_tag.policies.tag_pi0.configuration_tag_pi0 import TAGPI0Config
from lerobot_tag.policies.tag_pi0.modeling_tag_pi0 import TAGPI0Pytorch
from lerobot_tag.policies.tag_pi05.configuration_tag_pi05 import TAGPI05Config
from lerobot_tag.policies.tag_smolvla.configuration_tag_smolvla import TAGSmolVLAConfig
from lerobot_tag.policies.tag_smolvla.modeling_tag_smolvla import TAGVLAFlowMatching
from lerobot_tag.policies.tag_smolvla.smolvlm_config import (
    FAKE_IMAGE_TOKEN,
    GLOBAL_IMAGE_TOKEN,
    local_smolvlm,
    offline_smolvlm,
)
from lerobot_tag.policies.tag_smolvla.smolvlm_offline import OFFLINE_SMOLVLM_NAME, SMOLVLM2_500M_VOCABULARY_SIZE

from .helpers import KITS, make_policy, noise_for, preprocess, raw_observation

ROOT = Path(__file__).resolve().parents[2]
PALIGEMMA_HUB = "google/paligemma-3b-pt-224"


def full_features(res: int = 224):
    visual = PolicyFeature(FeatureType.VISUAL, (3, res, res))
    inputs = {
        "observation.images.front": visual,
        "observation.images.wrist": visual,
        "observation.state": PolicyFeature(FeatureType.STATE, (8,)),
    }
    return dict(input_features=inputs, output_features={"action": PolicyFeature(FeatureType.ACTION, (7,))})


def observation(res: int = 224) -> dict:
    obs = {k: torch.rand(1, 3, res, res) for k in ("observation.images.front", "observation.images.wrist")}
    obs["observation.state"] = torch.rand(1, 8)
    obs["task"] = ["pick up the red block"]
    return obs


def benchmark_module():
    spec = importlib.util.spec_from_file_location("full_size_benchmark", ROOT / "benchmarks" / "full_size.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


# --- PaliGemma's stand-in --------------------------------------------------------------------------------
def test_the_paligemma_stand_in_has_paligemmas_vocabulary_size_and_pi05s_prompt_words():
    tok = load_tokenizer(OFFLINE_PALIGEMMA_TOKENIZER_NAME)
    assert len(tok) == PALIGEMMA_VOCABULARY_SIZE == 257152
    ids = tok("Task: pick up the red block, State: 12 0 255;\nAction: ")["input_ids"]
    assert tok.unk_token_id not in ids and max(ids) < 257152
    assert tok.pad_token_id == 0  # PaliGemma's pad id too
    with pytest.raises(ValueError, match="another vocabulary"):
        register_word_tokenizer(OFFLINE_PALIGEMMA_TOKENIZER_NAME, ("other",), vocab_size=10)


def test_lerobots_own_pi0_processors_build_offline_with_the_stand_in():
    config = PI0Config(device="cpu", **full_features())
    real = tokenizer_processor.AutoTokenizer
    with standing_in_for(PALIGEMMA_HUB, OFFLINE_PALIGEMMA_TOKENIZER_NAME):
        pre, _ = make_pi0_pre_post_processors(config)
    assert tokenizer_processor.AutoTokenizer is real  # restored
    step = next(s for s in pre.steps if isinstance(s, tokenizer_processor.TokenizerProcessorStep))
    assert step.tokenizer_name == PALIGEMMA_HUB and len(step.input_tokenizer) == 257152
    batch = pre(observation())
    assert batch["observation.language.tokens"].shape == (1, config.tokenizer_max_length)


@pytest.mark.parametrize("config_cls", [TAGPI0Config, TAGPI05Config], ids=["tag_pi0", "tag_pi05"])
def test_a_full_size_paligemma_config_names_the_stand_in_and_tokenizes_offline(config_cls):
    from lerobot_tag import registry

    config = config_cls(device="cpu", tokenizer_name=OFFLINE_PALIGEMMA_TOKENIZER_NAME, **full_features())
    assert config.size is None and config.resolved_tokenizer_name == OFFLINE_PALIGEMMA_TOKENIZER_NAME
    pre, _ = registry.get(config.type).make_processors(config)
    tokens = pre(observation())["observation.language.tokens"]
    assert tokens.shape == (1, config.tokenizer_max_length) and int(tokens.max()) < 257152
    if config_cls is TAGPI0Config:  # the full-size module's token table is exactly the stand-in's size
        with torch.device("meta"):
            model = TAGPI0Pytorch(config)
        embed = model.paligemma_with_expert.paligemma.model.language_model.embed_tokens
        assert embed.num_embeddings == len(load_tokenizer(config.resolved_tokenizer_name))


# --- SmolVLM2-500M, local ----------------------------------------------------------------------------------
def test_the_offline_smolvlm_builds_lerobots_full_smolvla_without_the_hub():
    """On the meta device (no memory): tag_smolvla's and LeRobot's own SmolVLA modules from the local config
    have the same keys and shapes, SmolVLA's 450M parameters, 64 tokens per 512 px camera."""
    config = TAGSmolVLAConfig(device="cpu", vlm_model_name=OFFLINE_SMOLVLM_NAME, **full_features())
    assert config.size is None and config.resolved_tokenizer_name == OFFLINE_SMOLVLM_NAME
    real = smolvlm_with_expert.AutoConfig, smolvlm_with_expert.AutoProcessor
    with torch.device("meta"):
        ours = TAGVLAFlowMatching(config)
        with offline_smolvlm():
            theirs = VLAFlowMatching(SmolVLAConfig(device="cpu", vlm_model_name=OFFLINE_SMOLVLM_NAME))
    assert (smolvlm_with_expert.AutoConfig, smolvlm_with_expert.AutoProcessor) == real
    ours_sd, theirs_sd = ours.state_dict(), theirs.state_dict()
    assert ours_sd.keys() == theirs_sd.keys() and all(ours_sd[k].shape == theirs_sd[k].shape for k in ours_sd)
    assert 4.4e8 < sum(v.numel() for v in ours_sd.values()) < 4.6e8
    vlm = ours.vlm_with_expert
    assert len(vlm.get_vlm_model().text_model.layers) == 16 and vlm.expert_hidden_size == 720
    assert vlm.get_vlm_model().connector.modality_projection.proj.in_features == 768 * 4**2
    tok = vlm.processor.tokenizer
    assert len(tok) == SMOLVLM2_500M_VOCABULARY_SIZE == 49280
    assert tok.fake_image_token_id == tok.convert_tokens_to_ids(FAKE_IMAGE_TOKEN)
    assert tok.global_image_token_id == tok.convert_tokens_to_ids(GLOBAL_IMAGE_TOKEN)


def test_the_hub_smolvlm_stays_the_default_and_the_offline_one_has_no_weights():
    hub = TAGSmolVLAConfig(device="cpu")
    assert hub.vlm_model_name == "HuggingFaceTB/SmolVLM2-500M-Video-Instruct"
    real = smolvlm_with_expert.AutoConfig
    with local_smolvlm(hub):
        assert smolvlm_with_expert.AutoConfig is real  # the full size asks the hub
    offline = TAGSmolVLAConfig(device="cpu", vlm_model_name=OFFLINE_SMOLVLM_NAME, load_vlm_weights=True)
    with pytest.raises(ValueError, match="no weights to load"):
        with local_smolvlm(offline):
            pass


def test_the_offline_smolvla_processors_tokenize_with_the_stand_in():
    from lerobot_tag import registry

    config = TAGSmolVLAConfig(device="cpu", vlm_model_name=OFFLINE_SMOLVLM_NAME, **full_features())
    pre, _ = registry.get("tag_smolvla").make_processors(config)
    tokens = pre(observation())["observation.language.tokens"]
    assert int(tokens.max()) < 49280 and load_tokenizer(OFFLINE_SMOLVLM_NAME).unk_token_id not in tokens.tolist()[0]


# --- the FLOP floor ---------------------------------------------------------------------------------------
def test_the_flop_floor_sums_to_what_whole_chunks_count(kit):
    """benchmarks/full_size.py's floor is C E + 2 (P + N D) over C E + P + N D, from the counted embedding,
    prefix and expert step; FlopCounterMode over whole chunks (plain, guided with a cached background, erase,
    the two-pass reference) gives exactly those sums."""
    bench = benchmark_module()
    policy = make_policy(kit=kit)
    batch = preprocess(policy, raw_observation(1))
    noise = noise_for(policy, 1)
    flops = bench.flop_floor(policy, batch, noise)
    whole = bench.whole_chunk_flops(policy, batch, noise, kit.two_pass)
    assert flops["chunk"] == whole
    c, e, p, d, n = (flops[k] for k in ("cameras", "image_embed", "prefix", "expert_step", "steps"))
    assert flops["floor"]["TAG background, cached"] == pytest.approx(1 + (p + n * d) / (c * e + p + n * d))
    assert 1 < flops["floor"]["TAG background, cached"] < flops["floor"]["TAG erase (per-frame embed)"] < 2


def test_every_type_has_its_offline_fields():
    bench = benchmark_module()
    assert set(bench.OFFLINE_FIELDS) == set(KITS)
