"""docs/policy.md's ``model_size`` row: what LeRobot freezes in a tiny tag_smolvla, and why, checked on the model."""

import re
from pathlib import Path

import pytest
import torch

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.policies.factory import make_pre_post_processors

from lerobot_tag.policies.tag_smolvla.configuration_tag_smolvla import TAGSmolVLAConfig
from lerobot_tag.policies.tag_smolvla.modeling_tag_smolvla import TAGSmolVLAPolicy

REPO = Path(__file__).resolve().parents[1]
CAMERAS = ("observation.images.front", "observation.images.wrist")
VLM = "model.vlm_with_expert.vlm."
LAST = f"{VLM}model.text_model.layers.3."


def model_size_row() -> str:
    lines = (REPO / "docs" / "policy.md").read_text().splitlines()
    return next(line for line in lines if line.startswith("| `model_size` |"))


def documented(pattern: str) -> list[int]:
    m = re.search(pattern, model_size_row())
    assert m, pattern
    return [int(g.replace(",", "")) for g in m.groups()]


@pytest.fixture(scope="module")
def tiny():
    """A tiny tag_smolvla as the README's CPU recipe trains one (64 px front and wrist cameras, 4-d state and
    action, a chunk of 10)."""
    image = PolicyFeature(FeatureType.VISUAL, (3, 64, 64))
    config = TAGSmolVLAConfig(
        model_size="tiny",
        device="cpu",
        chunk_size=10,
        n_action_steps=5,
        counterfactual_prob=0.0,
        input_features={**dict.fromkeys(CAMERAS, image), "observation.state": PolicyFeature(FeatureType.STATE, (4,))},
        output_features={"action": PolicyFeature(FeatureType.ACTION, (4,))},
    )
    torch.manual_seed(0)
    return TAGSmolVLAPolicy(config)


def test_the_docs_count_what_lerobot_freezes_in_a_tiny_tag_smolvla(tiny):
    frozen_doc, total_doc, trainable_doc = documented(
        r"([\d,]+) of its ([\d,]+) parameters are frozen and ([\d,]+) train"
    )
    params = dict(tiny.named_parameters())
    total = sum(p.numel() for p in params.values())
    trainable = sum(p.numel() for p in params.values() if p.requires_grad)
    assert (total, trainable, total - trainable) == (total_doc, trainable_doc, frozen_doc)
    # what the row names: tiny unfreezes the VLM, LeRobot still freezes its last text layer (of 4), norm and lm_head
    assert (tiny.config.train_expert_only, tiny.config.freeze_vision_encoder) == (False, False)
    assert (
        len(tiny.model.vlm_with_expert.get_vlm_model().text_model.layers) == 4 and "layer 3 (of 4)" in model_size_row()
    )
    frozen = {n for n, p in params.items() if not p.requires_grad}
    assert frozen == {n for n in params if n.startswith(LAST)} | {
        f"{VLM}model.text_model.norm.weight",
        f"{VLM}lm_head.weight",
    }


def test_the_frozen_parameters_are_those_no_gradient_reaches_but_the_last_layers_keys_and_values(tiny):
    """Why LeRobot freezes them: with every parameter trainable, one training step's loss reaches none of them
    except the last layer's input norm and key and value projections, which the expert's last layer reads."""
    (feeding_doc,) = documented(r"([\d,]+) of the frozen ones, layer 3's `input_layernorm`, `k_proj` and `v_proj`")
    frozen = {n for n, p in tiny.named_parameters() if not p.requires_grad}
    tiny.train()
    for p in tiny.parameters():
        p.requires_grad_(True)
    g = torch.Generator().manual_seed(0)
    observation = {k: torch.rand(2, 3, 64, 64, generator=g) for k in CAMERAS}
    observation |= {"observation.state": torch.rand(2, 4, generator=g), "task": ["go to the red block"] * 2}
    preprocess, _ = make_pre_post_processors(tiny.config)
    batch = preprocess(observation)
    batch["action"] = torch.rand(2, 10, 4, generator=g)
    batch["action_is_pad"] = torch.zeros(2, 10, dtype=torch.bool)
    loss, _ = tiny.forward(batch)
    loss.backward()
    params = dict(tiny.named_parameters())
    no_gradient = {n for n, p in params.items() if p.grad is None or not p.grad.any()}
    feeding = {f"{LAST}input_layernorm.weight", f"{LAST}self_attn.k_proj.weight", f"{LAST}self_attn.v_proj.weight"}
    assert no_gradient == frozen - feeding
    assert sum(params[n].numel() for n in feeding) == feeding_doc
