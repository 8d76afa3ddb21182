"""lerobot_tag.attention: the captured attention, the share function, the scenes, the CLI, the report and the
demo figure."""

import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

# tests/ is not a package: pytest puts it on sys.path, so the policy tests' helpers import as ``policy.helpers``.
from policy.helpers import (
    CHUNK,
    FRONT,
    KITS,
    PALIGEMMA_KITS,
    PI0,
    SMOLVLA,
    WRIST,
    make_config,
    make_policy,
    noise_for,
    preprocess,
)
from policy.helpers import raw_observation as policy_observation

from lerobot.policies.smolvla.smolvlm_with_expert import SmolVLMWithExpertModel

from lerobot_tag.attention import AttentionCapture, capture_chunk, covered_patches, layout_for, object_shares
from lerobot_tag.attention.capture import has_layout
from lerobot_tag.attention.recipes import (
    outcomes,
    recipe_pairs,
    recipe_table,
    recipe_verdict,
    runs_table,
    runs_verdict,
    seed_differences,
)
from lerobot_tag.attention.runs import Run, load_run
from lerobot_tag.attention.share import attention_share, chance, patch_fractions
from lerobot_tag.attention.stats import compare_groups, paired_difference
from lerobot_tag.guidance.adapter import TAGPolicyAdapter
from lerobot_tag.guidance.construction import base_model_class
from lerobot_tag.policies.tag_smolvla import attention as smolvla_attention

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "checkpoints" / "tag_pi0_tiny_reach"
EVERY_KIT = pytest.mark.parametrize("kit", list(KITS.values()), ids=list(KITS))
PALIGEMMA = pytest.mark.parametrize("kit", PALIGEMMA_KITS, ids=[k.type for k in PALIGEMMA_KITS])


# --- capture ---------------------------------------------------------------------------------------
@torch.no_grad()
def lerobot_prefix(kit, policy, batch: dict) -> tuple[torch.Tensor, list[torch.Tensor], int]:
    """LeRobot's own prefix embeddings of ``batch`` (the base model's ``embed_prefix`` on the base policy's own
    image preprocessing), those images, and the length of the suffix (the base's ``embed_suffix``)."""
    model, base = policy.model, kit.base_policy_cls
    base_model = base_model_class(type(model), base)
    tokens, masks = batch["observation.language.tokens"], batch["observation.language.attention_mask"]
    x_t = torch.zeros(masks.shape[0], policy.config.chunk_size, policy.config.max_action_dim)
    t = torch.ones(masks.shape[0])
    if kit is SMOLVLA:  # the state is a prefix token, the suffix is the chunk
        images, img_masks = base.prepare_images(policy, batch)
        state = base.prepare_state(policy, batch)
        embs = base_model.embed_prefix(model, images, img_masks, tokens, masks, state=state)[0]
        suffix = base_model.embed_suffix(model, x_t, t)[0]
    else:  # pi0: a state token before the chunk; pi05: the chunk only
        images, img_masks = base._preprocess_images(policy, batch)
        embs = base_model.embed_prefix(model, images, img_masks, tokens, masks)[0]
        state = (base.prepare_state(policy, batch),) if kit is PI0 else ()
        suffix = base_model.embed_suffix(model, *state, x_t, t)[0]
    return embs, images, suffix.shape[1]


def expert_layers(kit, policy) -> list[bool]:
    """Per expert layer, whether it attends to the suffix too (self-attention) or to the prefix only."""
    if kit is SMOLVLA:
        cfg, n = policy.config, len(policy.model.vlm_with_expert.lm_expert.layers)
        every = cfg.self_attn_every_n_layers
        return [("cross" not in cfg.attention_mode) or (every > 0 and i % every == 0) for i in range(n)]
    return [True] * len(policy.model.paligemma_with_expert.gemma_expert.model.layers)


@EVERY_KIT
def test_captured_attention_has_one_distribution_per_action_token_layer_and_step(kit):
    policy = make_policy(kit=kit, guidance_scale=1.5)
    batch = preprocess(policy, policy_observation(2))
    _, att = capture_chunk(policy, batch, noise=noise_for(policy, 2))
    cfg = policy.config
    prefix, _, suffix = lerobot_prefix(kit, policy, batch)
    layers = expert_layers(kit, policy)
    cond, uncond = att.cond(), att.uncond()
    # steps x layers x B x action tokens x keys; the keys: LeRobot's prefix (two cameras' patches, the prompt, and
    # smolvla's state token), then the suffix (pi0's state token and the chunk; pi05's and smolvla's chunk)
    keys = prefix.shape[1] + suffix
    assert suffix == CHUNK + (1 if kit is PI0 else 0)
    assert cond.shape == uncond.shape == (cfg.denoising_steps, len(layers), 2, CHUNK, keys)
    assert layout_for(policy).num_layers(policy) == len(layers)
    assert att.uncond_steps == list(range(cfg.denoising_steps))
    # each row (mean over heads) is a distribution over every key, before any restriction to patches
    for w in (cond, uncond):
        assert torch.allclose(w.sum(-1), torch.ones(()), atol=1e-5)
        assert (w >= 0).all()
        for layer, self_attention in enumerate(layers):
            on_suffix = w[:, layer, ..., prefix.shape[1] :]
            # a cross-attention layer (smolvla's odd ones) reads the prefix only; a self-attention layer the chunk too
            assert (on_suffix.sum(-1) > 0).all() if self_attention else (on_suffix == 0).all()
    n = att.layout.num_patches
    assert att.patches(cond, "front").shape[-1] == n == 16
    assert att.layout.cameras == {FRONT: slice(0, n), WRIST: slice(n, 2 * n)}
    assert att.layout.grid == (4, 4)


@pytest.mark.parametrize(
    "kit, overrides",
    [(PI0, {}), (KITS["tag_pi05"], {}), (SMOLVLA, {}), (SMOLVLA, {"add_image_special_tokens": True})],
    ids=["tag_pi0", "tag_pi05", "tag_smolvla", "tag_smolvla-image_markers"],
)
def test_the_key_layout_names_each_cameras_patch_tokens_in_lerobots_prefix(kit, overrides):
    """Each camera's key columns hold exactly that camera's image embedding in the prefix LeRobot builds."""
    policy = make_policy(kit=kit, **overrides)
    batch = preprocess(policy, policy_observation(2))
    prefix, images, _ = lerobot_prefix(kit, policy, batch)
    layout = layout_for(policy).keys(policy, batch)
    assert list(layout.cameras) == [FRONT, WRIST]
    with torch.no_grad():
        for key, image in zip(layout.cameras, images, strict=False):
            (emb,) = policy.model.embed_images([image])
            assert emb.shape[1] == layout.num_patches
            torch.testing.assert_close(prefix[:, layout.cameras[key]], emb, rtol=0, atol=0)
    if overrides:  # two start markers and one end marker around each camera's tokens
        assert layout.cameras == {FRONT: slice(2, 18), WRIST: slice(21, 37)}


def instrumentation(policy) -> list:
    """Every module's hooks and instance attributes: what a recording could leave behind."""
    return [
        (name, sorted(vars(m)), list(m._forward_hooks), list(m._forward_pre_hooks))
        for name, m in policy.named_modules()
    ]


def shadowed(kit, policy) -> set[str]:
    """The layout's instrumentation: pi0/pi05 the expert's hooked attention modules, smolvla the methods it shadows."""
    if kit is SMOLVLA:
        return {f"vlm.{k}" for k in vars(policy.model.vlm_with_expert) if k == "eager_attention_forward"} | {
            f"model.{k}" for k in vars(policy.model) if k == "denoise_step"
        }
    layers = policy.model.paligemma_with_expert.gemma_expert.model.layers
    return {f"layer{i}" for i, layer in enumerate(layers) if layer.self_attn._forward_hooks}


@EVERY_KIT
@pytest.mark.parametrize("w", [1.0, 1.25])
def test_capturing_leaves_the_chunk_bit_identical_and_removes_its_instrumentation(kit, w):
    policy = make_policy(kit=kit, guidance_scale=w)
    batch = preprocess(policy, policy_observation(2))
    noise = noise_for(policy, 2)
    policy.reset()
    plain = policy.predict_action_chunk(batch, noise=noise)
    before = instrumentation(policy)  # after a plain chunk, which sets the sampler's own attributes
    with AttentionCapture(policy, batch):
        assert shadowed(kit, policy)  # the recording is in place inside the block
    captured, att = capture_chunk(policy, batch, noise=noise)
    policy.reset()
    after = policy.predict_action_chunk(batch, noise=noise)
    assert torch.equal(plain, captured) and torch.equal(plain, after)
    assert not shadowed(kit, policy) and instrumentation(policy) == before
    if kit is SMOLVLA:  # no shadowing attribute left: the methods are LeRobot's (and TAG's) own again
        assert "eager_attention_forward" not in vars(policy.model.vlm_with_expert)
        assert "denoise_step" not in vars(policy.model)
    assert (att.uncond() is None) == (w == 1.0)  # w = 1 is the plain policy: cond rows only
    # an error inside the block removes the recording too
    with pytest.raises(ZeroDivisionError), AttentionCapture(policy, batch):
        1 / 0  # noqa: B018
    assert instrumentation(policy) == before


@EVERY_KIT
def test_a_guidance_interval_gives_uncond_rows_only_on_its_steps(kit):
    policy = make_policy(kit=kit, guidance_scale=1.5, guidance_interval=[0.5, 1.0])
    batch = preprocess(policy, policy_observation(1))
    _, att = capture_chunk(policy, batch, noise=noise_for(policy, 1))
    steps = policy.config.denoising_steps
    assert att.uncond_steps == [s for s, g in enumerate(policy.config.guided_steps(steps)) if g]
    assert 0 < len(att.uncond_steps) < steps and att.cond().shape[0] == steps


def test_a_policy_without_a_layout_gets_the_adapters_error():
    class NoLayout(PI0.policy_cls):
        tag_attention_layout = TAGPolicyAdapter.tag_attention_layout  # the adapter's default

    assert all(has_layout(k.policy_cls) for k in KITS.values()) and not has_layout(NoLayout)
    policy = NoLayout(make_config(PI0))
    batch = preprocess(policy, policy_observation(1))
    message = "NoLayout provides no attention layout, which lerobot-tag-attention needs: implement tag_attention_layout"
    with pytest.raises(NotImplementedError, match=message):
        layout_for(policy)
    with pytest.raises(NotImplementedError, match=message):
        capture_chunk(policy, batch)


@PALIGEMMA
def test_the_hook_refuses_a_model_that_returns_no_probabilities(kit):
    policy = make_policy(kit=kit, guidance_scale=1.0)
    batch = preprocess(policy, policy_observation(1))
    attention = policy.model.paligemma_with_expert.gemma_expert.model.layers[0].self_attn
    with AttentionCapture(policy, batch):
        (hook,) = attention._forward_hooks.values()  # the layout's hook on the expert's first layer
        with pytest.raises(RuntimeError, match="returned no attention probabilities: the expert is not running eager"):
            hook(attention, (), (torch.zeros(1), None))


def test_the_smolvla_probabilities_reproduce_lerobots_eager_attention():
    """attention_probs (grouped key heads, a mask) times the values is LeRobot's eager_attention_forward output."""
    g = torch.Generator().manual_seed(0)
    batch, queries, keys, heads, kv_heads, dim = 2, 5, 7, 6, 2, 8
    query = torch.randn(batch, queries, heads, dim, generator=g)
    key, value = (torch.randn(batch, keys, kv_heads, dim, generator=g) for _ in range(2))
    mask = torch.rand(batch, queries, keys, generator=g) > 0.4
    mask[..., 0] = True
    owner = SimpleNamespace(num_attention_heads=heads, num_key_value_heads=kv_heads)
    out = SmolVLMWithExpertModel.eager_attention_forward(owner, mask, batch, dim, query, key, value)
    probs = smolvla_attention.attention_probs(mask, dim, query, key)
    assert probs.shape == (batch, heads, queries, keys)
    assert torch.allclose(probs.sum(-1), torch.ones(())) and (probs[~mask[:, None].expand_as(probs)] == 0).all()
    # each key head serves heads / kv_heads consecutive query heads, as LeRobot expands them
    grouped = value.repeat_interleave(heads // kv_heads, dim=2).transpose(1, 2)
    again = torch.matmul(probs, grouped).transpose(1, 2).reshape(out.shape)
    torch.testing.assert_close(again, out, rtol=1e-5, atol=1e-6)
    tiled = value.repeat(1, 1, heads // kv_heads, 1).transpose(1, 2)  # the other grouping does not reproduce it
    assert not torch.allclose(torch.matmul(probs, tiled).transpose(1, 2).reshape(out.shape), out, atol=1e-3)


def test_the_smolvla_recording_refuses_probabilities_that_do_not_reproduce_lerobots_output(monkeypatch):
    policy = make_policy(kit=SMOLVLA, guidance_scale=1.25)
    batch = preprocess(policy, policy_observation(1))
    right = smolvla_attention.attention_probs
    monkeypatch.setattr(smolvla_attention, "attention_probs", lambda *a: right(*a).flip(-1))  # wrong keys
    with pytest.raises(RuntimeError, match="does not reproduce SmolVLMWithExpertModel.eager_attention_forward"):
        capture_chunk(policy, batch, noise=noise_for(policy, 1))
    assert not shadowed(SMOLVLA, policy)  # and the methods are restored after the error
    monkeypatch.setattr(smolvla_attention, "attention_probs", right)
    _, att = capture_chunk(policy, batch, noise=noise_for(policy, 1))
    assert att.cond().shape[0] == policy.config.denoising_steps


@EVERY_KIT
def test_masks_are_resized_like_the_image(kit):
    """A mask goes to the model's frame by the base's own resize-with-pad: the patches it covers are those its
    pixels cover in the base's preprocessed image (pi0 and pi05 pad both sides, smolvla the left and top)."""
    policy = make_policy(kit=kit)
    layout = layout_for(policy)
    keys = layout.keys(policy, preprocess(policy, policy_observation(1)))
    square = torch.zeros(1, 32, 32, dtype=torch.bool)
    square[0, 0:4, 0:4] = True
    framed = layout.to_model_frame(policy, square)
    assert framed.shape == (1, *keys.resolution) and framed.dtype == torch.bool
    assert covered_patches(framed, keys.grid)[0].nonzero().flatten().tolist() == [0]
    tall = torch.zeros(1, 32, 16, dtype=torch.bool)  # padded in width to the model's square frame
    tall[0, 4:12, 2:6] = True
    image = tall.float()[:, None].expand(1, 3, 32, 16).contiguous()
    preprocess_images = kit.base_policy_cls.prepare_images if kit is SMOLVLA else kit.base_policy_cls._preprocess_images
    seen = preprocess_images(policy, {FRONT: image})[0][0]  # the camera first (pi0 adds the missing one after it)
    expected = covered_patches(seen[0, 0] > 0, keys.grid)  # the image in [-1, 1]: the mask's pixels are > 0
    assert expected.sum() > 0
    assert torch.equal(covered_patches(layout.to_model_frame(policy, tall), keys.grid)[0], expected)


def _synthetic_scene(seed: int):
    from lerobot_tag.attention.scene import Scene

    obs = policy_observation(1, seed=seed)
    target = obs["observation.images.front_target_mask"][0, 0].numpy() > 0.5
    other = np.zeros_like(target)
    other[40:50, 40:50] = True
    image = (obs[FRONT][0].permute(1, 2, 0).numpy() * 255).astype(np.uint8)
    return Scene("synthetic", seed, seed, obs["task"][0], obs, image, image, image, target, [other], ["blue"])


@EVERY_KIT
def test_scenes_analysed_as_one_batch_match_one_at_a_time(kit):
    from lerobot_tag.attention.analysis import analyze_scene, analyze_scenes

    policy = make_policy(kit=kit, guidance_scale=1.5)
    pre = lambda obs: preprocess(policy, obs)  # noqa: E731
    scenes = [_synthetic_scene(s) for s in (3, 4)]
    together = analyze_scenes(policy, pre, scenes, 1.5, "background")
    for scene, batched in zip(scenes, together, strict=True):
        alone = analyze_scene(policy, pre, scene, 1.5, "background")
        for branch in ("plain", "cond", "uncond"):
            assert batched[branch]["all"]["target"] == pytest.approx(alone[branch]["all"]["target"], abs=1e-5)
            assert batched[branch]["map"] == pytest.approx(alone[branch]["map"], abs=1e-6)
        assert batched["covered"]["target"] == alone["covered"]["target"] == [1, 2, 5, 6]  # rows 10-29, cols 20-39
    assert policy.config.guidance_scale == 1.5  # restored


# --- the share -------------------------------------------------------------------------------------
def _known_map() -> tuple[torch.Tensor, torch.Tensor, list[torch.Tensor]]:
    """A 64 px mask over a 4 x 4 grid of 16 px patches, with a known answer."""
    target = torch.zeros(64, 64, dtype=torch.bool)
    target[2:6, 2:6] = True  # 16 pixels of patch 0
    target[2:4, 16:18] = True  # 4 pixels of patch 1
    near = torch.zeros(64, 64, dtype=torch.bool)
    near[20:30, 20:30] = True  # inside patch 5 (rows 16-31, cols 16-31)
    hidden = torch.zeros(64, 64, dtype=torch.bool)
    attention = torch.full((16,), 0.2 / 13)
    attention[0], attention[1], attention[5] = 0.4, 0.1, 0.3
    return attention, target, [near, hidden]


def test_share_of_a_synthetic_map_has_the_known_answer():
    attention, target, distractors = _known_map()
    grid = (4, 4)
    assert patch_fractions(target, grid)[:2].tolist() == [16 / 256, 4 / 256]
    covered = covered_patches(target, grid)  # any pixel
    assert covered.nonzero().flatten().tolist() == [0, 1]
    assert attention_share(attention, covered) == pytest.approx(0.5)
    # normalized over the camera's patches: the camera's part of the whole row does not matter
    assert attention_share(0.3 * attention, covered) == pytest.approx(0.5)
    assert chance(covered) == 2 / 16
    assert not covered_patches(target, grid, min_fraction=0.5).any()  # smaller than half a patch
    shares = object_shares(attention, covered, [covered_patches(d, grid) for d in distractors])
    assert shares["target"] == pytest.approx(0.5)
    assert shares["distractors"] == pytest.approx([0.3, 0.0])
    assert shares["top_distractor_index"] == 0 and shares["target_above_distractors"]
    # batched maps: one share per row
    both = torch.stack([attention, torch.full((16,), 1 / 16)])
    assert attention_share(both, covered).tolist() == pytest.approx([0.5, 2 / 16])


def test_the_statistics_have_their_known_answers():
    g = compare_groups([2.0, 3.0, 4.0], [0.0, 1.0])
    assert (g.n_yes, g.n_no, g.auc, g.diff) == (3, 2, 1.0, 2.5)
    assert g.auc_low == 1.0 and g.diff_low > 0
    assert compare_groups([1.0], []) is None
    d = paired_difference([1.0, 2.0, 3.0, 4.0], [0.0, 1.0, 2.0, 3.0])
    assert (d.mean, d.low, d.high) == (1.0, 1.0, 1.0)


# --- scenes ----------------------------------------------------------------------------------------
def test_a_scene_is_the_experiments_episode_with_exact_masks():
    from lerobot_tag.attention.scene import SceneMaker, project_to_pixels

    with SceneMaker("d6") as maker:
        scene = maker.scene(100_000)
        env = maker.env
        cell = json.loads((REPO / "experiments/tag_clutter_10k/results/prob0.1_seed1/d6/w1.json").read_text())
        assert scene.episode_seed in {e["episode_seed"] for e in cell["episodes"]}
        assert len(scene.distractor_masks) == 6 and scene.target_mask.any()
        seg = env.segmentation("front")
        assert np.array_equal(scene.target_mask, seg == env.target_geom())  # the stream is the segmentation
        assert not any((scene.target_mask & m).any() for m in scene.distractor_masks)
        # the target block's centre projects into its own mask
        u, v = project_to_pixels(env, env.object_positions()[:1])[0]
        rows, cols = np.nonzero(scene.target_mask)
        assert cols.min() - 1 <= u <= cols.max() + 2 and rows.min() - 1 <= v <= rows.max() + 2
        assert scene.observation["task"] == [scene.instruction]


# --- end to end ------------------------------------------------------------------------------------
@pytest.mark.slow
def test_the_cli_runs_one_scene_end_to_end_resumes_and_reports(tmp_path):
    out = tmp_path / "att"
    exe = Path(sys.executable).parent / "lerobot-tag-attention"
    cmd = [str(exe), f"--policy_path={SHIPPED}", "--settings=[d6]", "--num_scenes=1", f"--output_dir={out}"]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    scene = json.loads((out / "d6" / "seed100000.json").read_text())
    assert (out / "d6" / "seed100000.png").stat().st_size > 10_000
    assert (out / "d6" / "seed100000.npz").is_file()
    for branch in ("plain", "cond", "uncond"):
        s = scene[branch]
        assert 0 <= s["all"]["target"] <= 1 and len(s["all"]["distractors"]) == 6
        assert len(s["per_layer"]) == 4 and len(s["per_step"]) == 10 and len(s["map"]) == 16
    run = json.loads((out / "run.json").read_text())
    assert run["policy_sha256"] == "e11220f4b7f5ff2d04f0534c222870792bc9316c8078322f05145091a7ba4f93"
    # a rerun skips the finished scene; other settings into the same folder are refused
    mtime = (out / "d6" / "seed100000.json").stat().st_mtime_ns
    assert subprocess.run(cmd, capture_output=True, text=True, timeout=600).returncode == 0
    assert (out / "d6" / "seed100000.json").stat().st_mtime_ns == mtime
    other = subprocess.run([*cmd, "--guidance_scale=2"], capture_output=True, text=True, timeout=600)
    assert other.returncode != 0 and "other settings" in other.stderr

    from lerobot_tag.attention.report import main as report

    doc = tmp_path / "docs" / "attention.md"
    report([str(out), "--output", str(doc), "--images", str(tmp_path / "docs" / "images")])
    text = doc.read_text()
    assert "prob0.1_seed1" in text and "e11220f4b7f5" in text and "images/attention_scenes.png" in text
    assert (tmp_path / "docs" / "images" / "attention_profiles.png").is_file()


@pytest.mark.slow
def test_the_demo_writes_its_attention_figure_next_to_its_table(tmp_path):
    from lerobot_tag import demo

    out = tmp_path / "demo"
    row = {"is_success": True, "wrong_object": False, "near_miss": False, "process_score": 1.0, "rollout_start": True}
    for w in ("1", "1.25"):  # finished evaluations: the demo reuses them and runs no lerobot-eval
        d = out / f"eval_w{w}"
        d.mkdir(parents=True)
        (d / "eval_info.json").write_text("{}")
        (d / "metrics.jsonl").write_text(json.dumps(row) + "\n")
    demo.main(["--output-dir", str(out), "--checkpoint", str(SHIPPED), "--num-distractors", "3"])
    assert (out / "demo_results.json").is_file()
    assert (out / "demo_attention.png").stat().st_size > 10_000


def _scene(seed: int, target_weight: float) -> dict:
    """A scene whose action tokens look ``target_weight`` times more at the target's patch than at any other."""
    m = np.ones(10)
    m[0] = target_weight
    m = m * np.random.default_rng(seed).uniform(0.9, 1.1, size=10)
    return {
        "reset_seed": seed,
        "episode_seed": seed,
        "covered": {"target": [0], "distractors": [[1], [2]]},
        "plain": {"map": m.tolist(), "all": {"target": float(m[0] / m.sum())}},
    }


def _run(name: str, target_weight: float, seeds=range(30), cells=None):
    return Run(
        Path("attention") / name,
        {"policy_type": "tag_pi0"},
        {"d6": [_scene(s, target_weight) for s in seeds]},
        cells=cells or {},
    )


def test_the_recipes_are_compared_seed_by_seed_on_the_same_scenes_and_on_the_target_itself():
    """Swap runs that look twice as much at the target as uniform baselines: each seed's row and the pooled row show
    a larger share, and the target-over-distractor excess too; a seed with only one recipe is not paired."""
    runs = [
        _run("prob0.1_seed1", 2.0),
        _run("prob0_seed1", 1.0),
        _run("prob0.1_seed2", 2.0),
        _run("prob0_seed2_retrain", 1.0),
        _run("prob0.1_seed3", 2.0),
    ]
    pairs = recipe_pairs(runs)
    assert [(seed, swap.name, base.name) for seed, swap, base in pairs] == [
        (1, "prob0.1_seed1", "prob0_seed1"),
        (2, "prob0.1_seed2", "prob0_seed2_retrain"),
    ]
    rows = [[c.strip() for c in line.split("|")] for line in recipe_table(seed_differences(pairs))[2:]]
    assert [r[2] for r in rows] == ["1", "2", "all 2 (scene pairs pooled)"]
    assert [r[4] for r in rows] == ["prob0_seed1", "prob0_seed2_retrain", ""]
    for r in rows:
        assert float(r[7].split()[0]) > 0.05 and r[8] == "< 1e-4"  # swap - baseline, paired by scene
        assert float(r[9].split()[0]) > 0.05  # on the target itself, not on every block
    assert rows[2][10] == "60"
    verdict = recipe_verdict(seed_differences(pairs), len(pairs))
    assert "`d6`, 2 training seeds: the swap's run has the larger plain target share in 2" in verdict[0]
    assert "p = 0.5" in verdict[2]


def test_two_folders_of_one_training_run_are_refused_with_the_fix():
    with pytest.raises(ValueError, match="a run has one checkpoint: remove the folder"):
        recipe_pairs([_run("prob0_seed1", 1.0), _run("prob0_seed1_retrain", 1.0)])


def test_every_run_says_whether_its_share_predicts_its_own_success():
    """A run whose successful episodes are those it looks at the target in: AUC 1; a run without cells: not joined."""
    looking = [_scene(s, 3.0) for s in range(20)]
    scenes = looking + [_scene(s, 1.0) for s in range(20, 40)]
    episodes = {s["episode_seed"]: {"is_success": s["reset_seed"] < 20} for s in scenes}
    joined = Run(
        Path("attention/prob0.1_seed1"), {"policy_type": "tag_pi0"}, {"d6": scenes}, cells={"d6": {"w1": episodes}}
    )
    rows = runs_table(outcomes([joined, _run("prob0_seed1", 1.0)]))
    first, second = ([c.strip() for c in line.split("|")] for line in rows[2:])
    assert first[6] == "20 / 20" and first[7].startswith("1.000")
    assert second[6] == "not joined with cells"
    assert runs_verdict(outcomes([joined, _run("prob0_seed1", 1.0)])) == (
        "Does the share predict success? In 1 of 1 run-settings the AUC interval excludes 0.5 (uncorrected); "
        "prob0.1_seed1 on `d6`: higher in successes."
    )


def test_a_run_is_joined_only_with_cells_of_its_own_checkpoint(tmp_path):
    folder = tmp_path / "attention" / "prob0_seed2"
    (folder / "d6").mkdir(parents=True)
    (folder / "run.json").write_text(
        json.dumps(
            {
                "settings": ["d6"],
                "policy_sha256": "new",
                "guidance_scale": 1.25,
                "uncond_mode": "background",
                "experiment_run": "prob0_seed2",
            }
        )
    )
    (folder / "d6" / "seed7.json").write_text(json.dumps(_scene(7, 1.0)))
    cell = tmp_path / "results" / "prob0_seed2" / "d6" / "w1.json"
    cell.parent.mkdir(parents=True)
    # a retrained run's old cell, an unrecorded one, and one of this checkpoint
    for sha, joined in (("old", False), (None, False), ("new", True)):
        cell.write_text(
            json.dumps(
                {
                    "provenance": {"checkpoint": {"sha256": sha}} if sha else {"status": "unrecorded"},
                    "episodes": [{"episode_seed": 7, "is_success": True}],
                }
            )
        )
        assert bool(load_run(folder, tmp_path / "results").cells) is joined


def test_the_results_page_summarises_the_attention_folders_its_config_names(tmp_path):
    """A config with attention_dir: the experiment's page gets the recipe table of the folders there and links the
    attention page; without it, no such section."""
    from lerobot_tag.experiment.report import write_report

    results = tmp_path / "experiment" / "results"
    cell = results / "prob0.1_seed1" / "d6" / "w1.json"
    cell.parent.mkdir(parents=True)
    cell.write_text(
        json.dumps(
            {
                "run": "prob0.1_seed1",
                "counterfactual_prob": 0.1,
                "train_seed": 1,
                "setting": {"name": "d6"},
                "guidance_scale": 1.0,
                "uncond_mode": None,
                "n_episodes": 2,
                "episodes": [
                    {
                        "episode_seed": i,
                        "instruction": "go to the red block",
                        "steps": 20,
                        "is_success": i == 0,
                        "wrong_object": False,
                        "near_miss": False,
                        "process_score": 1.0,
                    }
                    for i in range(2)
                ],
            }
        )
    )
    for name, weight in (("prob0.1_seed1", 2.0), ("prob0_seed1", 1.0)):
        folder = tmp_path / "attention" / name
        (folder / "d6").mkdir(parents=True)
        (folder / "run.json").write_text(
            json.dumps(
                {
                    "settings": ["d6"],
                    "policy_sha256": name,
                    "guidance_scale": 1.25,
                    "uncond_mode": "background",
                    "policy_type": "tag_pi0",
                }
            )
        )
        for s in range(20):
            (folder / "d6" / f"seed{s}.json").write_text(json.dumps(_scene(s, weight)))
    config = tmp_path / "experiment" / "config.yaml"
    page = tmp_path / "docs" / "results.md"
    config.write_text(f"attention_dir: {tmp_path / 'attention'}\n")
    text = write_report(results, page, tmp_path / "docs" / "images", config)
    section = text.split("## Where the action tokens look")[1].split("\n## ")[0]
    assert "[attention.md](attention.md)" in section
    row = next(line for line in section.splitlines() if line.startswith("| d6 | 1 | prob0.1_seed1 |"))
    assert float(row.split("|")[7].split()[0]) > 0.05  # the swap run looks at the target more, paired by scene
    config.write_text("train_setting: nominal\n")
    assert "## Where the action tokens look" not in write_report(results, page, tmp_path / "docs" / "images", config)


def test_the_report_writes_beside_the_run_unless_asked_for_the_projects_docs(tmp_path, monkeypatch, capsys):
    """In a user's clone (here: the working directory), the report's default leaves docs/attention.md and docs/images
    alone: the page goes to <run>/report/; --docs is what writes the project's page, and each page names the command
    that writes it where it is."""
    import shutil

    from lerobot_tag.attention.report import main as report

    run = tmp_path / "attention" / "prob0.1_seed1"
    shutil.copytree(REPO / "experiments/tag_clutter_10k/attention/prob0.1_seed1", run)
    monkeypatch.chdir(tmp_path)
    results = str(REPO / "experiments/tag_clutter_10k/results")
    report([str(run), "--results", results])
    page = run / "report" / "attention.md"
    assert capsys.readouterr().out.strip() == f"wrote {page} and its figures in {run / 'report' / 'images'}"
    assert not (tmp_path / "docs").exists()
    text = page.read_text()
    assert f"python -m lerobot_tag.attention.report {run} --results {results}`" in text
    assert "![" in text and "(images/attention_scenes.png)" in text
    for name in ("attention_scenes.png", "attention_profiles.png"):
        assert (run / "report" / "images" / name).stat().st_size > 10_000

    report([str(run), "--results", results, "--docs"])
    docs = (tmp_path / "docs" / "attention.md").read_text()
    assert f"python -m lerobot_tag.attention.report {run} --docs --results {results}`" in docs
    assert (tmp_path / "docs" / "images" / "attention_profiles.png").is_file()
    with pytest.raises(SystemExit):
        report([str(run), "--docs", "--output", "elsewhere.md"])


def test_the_projects_attention_page_names_the_flag_that_regenerates_it():
    from lerobot_tag.attention.report import DEFAULT_RESULTS, report_command
    from lerobot_tag.attention.runs import run_folders

    folders = run_folders(REPO / "experiments/tag_clutter_10k/attention")
    relative = [f.relative_to(REPO) for f in folders]
    command = report_command(relative, Path("docs/attention.md"), Path("docs/images"), Path(DEFAULT_RESULTS))
    assert command.endswith(" --docs")
    assert f"Generated by `{command}`" in (REPO / "docs" / "attention.md").read_text()
