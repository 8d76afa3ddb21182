"""Guidance variants (``--policy.guider``): the default is TAG's rule bit for bit, each diffusers guider equals its
paper's formula on hand-made velocities, state never crosses chunks, and the field parses and saves."""

import draccus
import pytest
import torch

from lerobot_tag.guidance.guiders import APGConfig, CFGConfig, CFGZeroStarConfig, GuiderConfig, TAGRule
from lerobot_tag.guidance.rule import tag_velocity

from .helpers import make_policy, noise_for, preprocess, raw_observation

pytestmark = pytest.mark.contract  # a guider is part of the shared sampler: it runs on the fourth adapter too


def _pair(seed=0, b=3, t=10, d=8):
    g = torch.Generator().manual_seed(seed)
    return torch.randn(b, t, d, generator=g), torch.randn(b, t, d, generator=g)


def _std(x):
    return x.std(dim=(1, 2), keepdim=True)


def test_the_default_is_tags_rule_and_diffusers_cfg_without_rescale_is_the_same_bit_for_bit():
    from diffusers.guiders import ClassifierFreeGuidance

    from lerobot_tag.guidance.guiders import DiffusersGuider

    v_c, v_u = _pair()
    assert isinstance(CFGConfig().build(), TAGRule)
    for w in (1.25, 3.0, 8.0):
        ours = CFGConfig().build()(v_c, v_u, w, 0, 10, torch.ones(3))
        assert torch.equal(ours, tag_velocity(v_c, v_u, w))
        theirs = DiffusersGuider(ClassifierFreeGuidance())(v_c, v_u, w, 0, 10, torch.ones(3))
        assert torch.equal(theirs, ours)


@pytest.mark.parametrize("mode", ["background", "black", "erase"])
def test_the_default_guider_keeps_every_chunk_bit_identical(kit, mode, monkeypatch):
    # the chunk with the default guider against the same sampler whose rule is the bare tag_velocity
    policy = make_policy(kit=kit, guidance_scale=1.5, uncond_mode=mode)
    batch = preprocess(policy, raw_observation(2))
    noise = noise_for(policy, 2)
    default = policy.predict_action_chunk(batch, noise=noise.clone())

    class Bare:
        def reset(self):
            pass

        def __call__(self, v_c, v_u, w, step, n, t):
            return tag_velocity(v_c, v_u, w)

    monkeypatch.setattr(CFGConfig, "build", lambda self: Bare())
    policy.model.__dict__.pop("_tag_guider", None)  # the guider built for the first chunk
    policy.reset()
    assert torch.equal(policy.predict_action_chunk(batch, noise=noise.clone()), default)


def test_rescale_equals_its_formula():
    v_c, v_u = _pair(1)
    w, phi = 3.0, 0.7
    cfg = v_u + w * (v_c - v_u)
    expected = phi * cfg * _std(v_c) / _std(cfg) + (1 - phi) * cfg  # Lin et al. 2024, eq. 15-16
    got = CFGConfig(guidance_rescale=phi).build()(v_c, v_u, w, 0, 10, torch.ones(3))
    torch.testing.assert_close(got, expected)


def _apg_update(v_c, diff, eta, threshold):
    """APG (Sadat et al. 2024): the (momentum-averaged) update with its norm capped, split into the parts parallel
    and orthogonal to the conditional prediction, the parallel part weighted by eta (norms over a sample's chunk)."""
    if threshold > 0:
        norm = diff.flatten(1).norm(dim=1).view(-1, 1, 1)
        diff = diff * torch.clamp(threshold / norm, max=1.0)
    unit = v_c / v_c.flatten(1).norm(dim=1).view(-1, 1, 1)
    parallel = (diff * unit).sum(dim=(1, 2), keepdim=True) * unit
    return diff - parallel + eta * parallel


def test_apg_equals_its_formula_with_momentum_over_the_steps_of_a_chunk():
    guider = APGConfig(eta=0.3, norm_threshold=2.0, momentum=-0.5).build()
    guider.reset()  # before a chunk
    running = None
    for step in range(3):
        v_c, v_u = _pair(10 + step)
        running = (v_c - v_u) if running is None else (v_c - v_u) + (-0.5) * running  # the momentum average
        expected = v_u + 2.0 * _apg_update(v_c, running, 0.3, 2.0)
        torch.testing.assert_close(guider(v_c, v_u, 2.0, step, 10, torch.ones(3)), expected, atol=1e-5, rtol=1e-5)


def test_apg_with_eta_1_and_no_cap_is_cfg():
    v_c, v_u = _pair(2)
    got = APGConfig(eta=1.0).build()(v_c, v_u, 3.0, 0, 10, torch.ones(3))
    torch.testing.assert_close(got, tag_velocity(v_c, v_u, 3.0), atol=1e-5, rtol=1e-5)


def test_cfg_zero_star_equals_its_formula():
    v_c, v_u = _pair(3)
    guider = CFGZeroStarConfig(zero_init_steps=2).build()
    for step in (0, 1):  # the first steps: zero velocity (the sample stays where it is)
        assert torch.equal(guider(v_c, v_u, 3.0, step, 10, torch.ones(3)), torch.zeros_like(v_c))
    alpha = (v_c * v_u).sum(dim=(1, 2), keepdim=True) / ((v_u**2).sum(dim=(1, 2), keepdim=True) + 1e-8)
    expected = alpha * v_u + 3.0 * (v_c - alpha * v_u)  # Fan et al. 2025, the optimised scale s*
    torch.testing.assert_close(guider(v_c, v_u, 3.0, 2, 10, torch.ones(3)), expected, atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize(
    "guider", [APGConfig(eta=0.5, momentum=-0.5), CFGZeroStarConfig(), CFGConfig(guidance_rescale=0.7)]
)
def test_every_guider_runs_in_the_policy_and_its_state_never_crosses_chunks(kit, guider):
    policy = make_policy(kit=kit, guidance_scale=2.0, guider=guider)
    batch = preprocess(policy, raw_observation(2))
    noise = noise_for(policy, 2)
    first = policy.predict_action_chunk(batch, noise=noise.clone())
    again = policy.predict_action_chunk(batch, noise=noise.clone())  # same episode, next chunk: no leaked momentum
    policy.reset()
    after_reset = policy.predict_action_chunk(batch, noise=noise.clone())
    assert torch.isfinite(first).all() and torch.equal(first, again) and torch.equal(first, after_reset)
    plain = make_policy(kit=kit, guidance_scale=2.0)  # the same weights (seed 0) with TAG's rule
    assert (plain.predict_action_chunk(batch, noise=noise.clone()) - first).abs().max() > 1e-6


def test_w1_is_the_plain_policy_for_every_guider(kit):
    batch = preprocess(make_policy(kit=kit), raw_observation(2))
    noise = noise_for(make_policy(kit=kit), 2)
    chunks = [
        make_policy(kit=kit, guidance_scale=1.0, guider=g).predict_action_chunk(batch, noise=noise.clone())
        for g in (CFGConfig(), APGConfig(eta=0.2), CFGZeroStarConfig())
    ]
    assert all(torch.equal(c, chunks[0]) for c in chunks)


def test_the_guider_parses_from_the_cli_saves_and_reloads(kit, tmp_path):
    cfg = draccus.parse(kit.config_cls, args=["--model_size=tiny", "--guider.type=apg", "--guider.eta=0.5"])
    assert isinstance(cfg.guider, APGConfig) and cfg.guider.eta == 0.5 and cfg.guider.type == "apg"
    policy = make_policy(kit=kit, guider=APGConfig(eta=0.25, norm_threshold=3.0))
    policy.save_pretrained(tmp_path)
    loaded = kit.policy_cls.from_pretrained(tmp_path)
    assert loaded.config.guider == APGConfig(eta=0.25, norm_threshold=3.0)
    assert isinstance(make_policy(kit=kit).config.guider, CFGConfig)


@pytest.mark.parametrize(
    ("guider", "message"),
    [
        (APGConfig(eta=-1.0), "guider.eta=-1.0"),
        (APGConfig(momentum=1.5), "guider.momentum=1.5"),
        (CFGConfig(guidance_rescale=2.0), "guider.guidance_rescale=2.0"),
        (CFGZeroStarConfig(zero_init_steps=-1), "guider.zero_init_steps=-1"),
    ],
)
def test_bad_guider_settings_are_refused_at_construction_and_on_a_live_policy(kit, guider, message):
    with pytest.raises(ValueError, match=message):
        make_policy(kit=kit, guider=guider)
    policy = make_policy(kit=kit, guidance_scale=1.5)
    policy.config.guider = guider
    with pytest.raises(ValueError, match=message):
        policy.predict_action_chunk(preprocess(policy, raw_observation(1)))


def test_the_known_guiders():
    assert set(GuiderConfig.get_known_choices()) == {"cfg", "apg", "cfg_zero_star"}
