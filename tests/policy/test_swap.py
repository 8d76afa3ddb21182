"""The training-time counterfactual swap: a registered processor step in the tag_pi0 preprocessor."""

import pytest
import torch

from lerobot.processor import ProcessorStepRegistry

from lerobot_tag import naming
from lerobot_tag.counterfactual import COUNTERFACTUAL_SWAP_STEP, SWAPPED_KEY, CounterfactualSwapProcessorStep
from lerobot_tag.policies.tag_pi0.processor_tag_pi0 import make_tag_pi0_pre_post_processors

from .helpers import FRONT, WRIST, make_config, raw_observation


def training_batch(n, seed=0):
    batch = raw_observation(n, seed=seed)
    batch["action"] = torch.zeros(n, 8, 4)
    return batch


def test_swap_hits_about_ten_percent_and_only_guided_cameras():
    torch.manual_seed(0)
    pre, _ = make_tag_pi0_pre_post_processors(make_config())
    n = 4000
    batch = training_batch(n)
    out = pre(dict(batch))
    swapped = out[SWAPPED_KEY]
    rate = swapped.float().mean().item()
    assert 0.085 < rate < 0.115, rate  # binomial(4000, 0.1): +-3.2 sigma
    erased = batch[naming.erased_key(FRONT)]
    assert torch.equal(out[FRONT][swapped], erased[swapped])
    assert torch.equal(out[FRONT][~swapped], batch[FRONT][~swapped])
    assert torch.equal(out[WRIST], batch[WRIST])  # never the wrist camera
    assert not any(naming.is_counterfactual_key(k) for k in out)  # streams dropped on training batches


def test_no_swap_at_inference_even_with_erased_streams():
    pre, _ = make_tag_pi0_pre_post_processors(make_config(counterfactual_prob=1.0))
    obs = raw_observation(16)
    out = pre(dict(obs))
    assert torch.equal(out[FRONT], obs[FRONT])
    assert torch.equal(out[naming.erased_key(FRONT)], obs[naming.erased_key(FRONT)])  # kept for uncond_mode=erase
    assert SWAPPED_KEY not in out


def test_training_without_erased_streams_fails_clearly_unless_prob_is_zero():
    batch = training_batch(4)
    del batch[naming.erased_key(FRONT)]
    pre, _ = make_tag_pi0_pre_post_processors(make_config())
    with pytest.raises(ValueError, match="counterfactual_prob=0"):
        pre(dict(batch))
    pre0, _ = make_tag_pi0_pre_post_processors(make_config(counterfactual_prob=0.0))
    out = pre0(dict(batch))
    assert torch.equal(out[FRONT], batch[FRONT])


def test_step_is_registered_and_saved_with_the_pipeline(tmp_path):
    assert ProcessorStepRegistry.get(COUNTERFACTUAL_SWAP_STEP) is CounterfactualSwapProcessorStep
    pre, _ = make_tag_pi0_pre_post_processors(make_config(counterfactual_prob=0.3))
    pre.save_pretrained(tmp_path)
    from lerobot.processor import PolicyProcessorPipeline

    loaded = PolicyProcessorPipeline.from_pretrained(tmp_path, config_filename=f"{pre.name}.json")
    steps = [s for s in loaded.steps if isinstance(s, CounterfactualSwapProcessorStep)]
    assert len(steps) == 1 and steps[0].prob == 0.3 and steps[0].guided_cameras == [FRONT]
    with pytest.raises(ValueError, match="wrist"):
        CounterfactualSwapProcessorStep(guided_cameras=[WRIST])
