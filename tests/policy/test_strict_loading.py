"""Strict loading, tensor by tensor: every deletion from a checkpoint fails to load, or is proven harmless.

LeRobot's pi0 / pi05 key fixer writes a copy of PaliGemma's ``lm_head`` as the token embeddings (openpi
stores them tied). The tiny sizes build them untied and never use the head, so a checkpoint without
its embeddings must fail, not load the head's random values as embeddings (actions changed by up to 2.7).
"""

import pytest
import torch
from safetensors.torch import load_file, save_file

from lerobot_tag.guidance.loading import load_strict
from lerobot_tag.policies.common.paligemma import EMBED_TOKENS

from .helpers import PALIGEMMA_KITS, make_policy, noise_for, preprocess, raw_observation


def test_each_deleted_tensor_fails_to_load_or_leaves_the_chunk_unchanged(kit):
    source = make_policy(seed=1, kit=kit, guidance_scale=1.5)
    state = {k: v.clone() for k, v in source.state_dict().items()}
    batch = preprocess(source, raw_observation(2))
    noise = noise_for(source, 2)
    expected = source.predict_action_chunk(batch, noise=noise.clone())
    target = make_policy(seed=2, kit=kit, guidance_scale=1.5)  # other weights: a tensor not loaded stays wrong
    harmless = []
    for key in state:
        damaged = {k: v for k, v in state.items() if k != key}
        try:
            load_strict(target, target._tag_fix_state_dict(damaged), "ckpt", "tiny")
        except ValueError as e:
            assert key in str(e)
            continue
        # It loaded: the chunk must be the source's (the tensor is unused or tied), from a fresh policy.
        fresh = make_policy(seed=3, kit=kit, guidance_scale=1.5)
        load_strict(fresh, fresh._tag_fix_state_dict(damaged), "ckpt", "tiny")
        assert torch.equal(fresh.predict_action_chunk(batch, noise=noise.clone()), expected), key
        harmless.append(key)
    # Only the language-model heads, which no TAG type uses, may be absent.
    assert all(k.endswith("lm_head.weight") for k in harmless), harmless


@pytest.mark.parametrize("kit", PALIGEMMA_KITS, ids=[k.type for k in PALIGEMMA_KITS])
def test_a_checkpoint_without_its_token_embeddings_is_refused(kit, tmp_path):
    make_policy(kit=kit).save_pretrained(tmp_path)
    state = load_file(str(tmp_path / "model.safetensors"))
    del state[EMBED_TOKENS]
    save_file(state, str(tmp_path / "model.safetensors"))
    with pytest.raises(ValueError, match=r"1 missing \['" + EMBED_TOKENS):
        kit.policy_cls.from_pretrained(tmp_path)


def test_a_tensor_of_another_shape_names_it_and_the_configuration(kit, tmp_path):
    make_policy(kit=kit, max_action_dim=16).save_pretrained(tmp_path)
    message = r"have other shapes .*action_in_proj.weight \(.*\) \(this policy: .*saved by another configuration"
    with pytest.raises(ValueError, match=message):
        kit.policy_cls.from_pretrained(tmp_path, config=make_policy(kit=kit).config)


def test_renamed_tensors_are_told_apart_from_a_model_size_mismatch(kit, tmp_path):
    make_policy(kit=kit).save_pretrained(tmp_path)
    state = load_file(str(tmp_path / "model.safetensors"))
    key = next(k for k in state if "action_out_proj.weight" in k)
    state[key.replace("action_out_proj", "action_out_projection")] = state.pop(key)
    save_file(state, str(tmp_path / "model.safetensors"))
    with pytest.raises(ValueError, match=r"does not name the tensors .*written by other code or edited or damaged"):
        kit.policy_cls.from_pretrained(tmp_path)
