"""The grounding pretraining at toy size, through its real path: tag_clutter scenes with exact masks, each tiny TAG
policy's own preprocessor and prefix, a base checkpoint that loads strictly and samples, resume, and the metrics."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from lerobot.policies.factory import make_pre_post_processors

from lerobot_tag import naming, registry
from lerobot_tag.guidance.loading import check_state_dict
from lerobot_tag.pretraining import RECORD, PretrainSpec, pretrain
from lerobot_tag.pretraining.grounding import FRONT, build_policy, raw_rows, vlm_module
from lerobot_tag.pretraining.metrics import grounding_metrics
from lerobot_tag.pretraining.scenes import SHARD, load_scenes
from lerobot_tag.reporting import provenance

TYPES = list(registry.BUILTIN)


def toy_spec(**overrides) -> PretrainSpec:
    kwargs = dict(
        steps=3, batch_size=4, scenes=4, held_out_scenes=2, save_freq=2, warmup_steps=1, settings=["nominal", "d6"]
    )
    return PretrainSpec(**{**kwargs, **overrides})


@pytest.fixture(scope="module")
def scenes_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("scenes")


@pytest.fixture(scope="module")
def bases(tmp_path_factory, scenes_dir) -> dict[str, tuple[Path, dict]]:
    """One toy base per policy type (the scenes rendered once for all of them)."""
    root = tmp_path_factory.mktemp("bases")
    out = {}
    for policy_type in TYPES:
        base = root / policy_type
        out[policy_type] = (base, pretrain(policy_type, toy_spec(), base, root / f"work_{policy_type}", scenes_dir))
    return out


def test_the_scenes_are_the_envs_with_a_mask_and_an_instruction_per_block(scenes_dir):
    scenes = load_scenes(scenes_dir, ["nominal", "d6"], 50_000_000, 4, 64, "scenes")
    assert list(scenes.settings) == ["nominal", "d6", "nominal", "d6"]
    assert list(scenes.reset_seeds) == [50_000_000 + i for i in range(4)]
    assert list(scenes.num_objects) == [4, 7, 4, 7]
    for i in range(4):
        named = scenes.instructions[i, : scenes.num_objects[i]]
        assert all(t.startswith("go to the ") and t.endswith(" block") for t in named) and len(set(named)) == len(named)
        shown = set(np.unique(scenes.objects[i])) - {-1}
        assert shown <= set(range(scenes.num_objects[i])) and 0 in shown  # the target is in view
    # the same scenes as SceneMaker gives lerobot-tag-attention (the target's mask is the env's own stream)
    from lerobot_tag.attention.scene import SceneMaker

    with SceneMaker("d6") as maker:
        scene = maker.scene(50_000_001)
    assert np.array_equal(scenes.front[1], scene.image)
    assert np.array_equal(scenes.objects[1] == 0, scene.target_mask)
    assert scenes.instructions[1, 0] == scene.instruction and scenes.episode_seeds[1] == scene.episode_seed
    # cached: a second load renders nothing and gives the same arrays
    again = load_scenes(scenes_dir, ["nominal", "d6"], 50_000_000, 4, 64, "scenes")
    assert np.array_equal(again.front, scenes.front) and SHARD >= 4


@pytest.mark.parametrize("policy_type", TYPES)
def test_the_base_loads_strictly_samples_and_kept_the_action_expert(policy_type, bases):
    base, record = bases[policy_type]
    policy_cls = registry.get(policy_type).policy_cls
    fresh = build_policy(policy_type, 64, init_seed=0)  # what the pretraining started from
    saved = load_file(str(base / "model.safetensors"))
    assert check_state_dict(fresh, saved, str(base), "tiny") == []  # no missing, unexpected or reshaped tensor
    loaded = policy_cls.from_pretrained(base).eval()
    assert loaded.config.model_size == "tiny" and loaded.config.type == policy_type

    # only the VLM moved: the action expert and the other layers are as LeRobot's constructor made them
    vlm = {f"model.{n}" for n, _ in fresh.model.named_parameters() if n.startswith(_vlm_prefix(fresh))}
    assert vlm and len(vlm) == len(list(vlm_module(fresh).parameters()))
    moved = {k for k, v in fresh.state_dict().items() if not torch.equal(v, loaded.state_dict()[k])}
    assert moved and moved <= vlm
    # LeRobot's own factory loads the saved processors; a chunk from a scene's observation is finite
    pre, post = make_pre_post_processors(loaded.config, pretrained_path=str(base))
    from lerobot_tag.attention.scene import SceneMaker

    with SceneMaker("nominal") as maker:
        obs = maker.scene(123).observation
    keep = {*loaded.config.input_features, naming.background_key(FRONT), "task"}  # the uncond image of w = 1.25
    obs = {k: v for k, v in obs.items() if k in keep}
    chunk = post(loaded.predict_action_chunk(pre(obs)))
    assert chunk.shape == (1, loaded.config.chunk_size, 4) and torch.isfinite(chunk).all()

    # the record beside it
    assert record == json.loads((base / RECORD).read_text())
    assert record["model_sha256"] == provenance.sha256_file(base / "model.safetensors")
    assert record["policy_type"] == policy_type and record["steps"] == 3
    assert record["data"]["training_reset_seeds"] == [50_000_000, 50_000_003]
    assert record["data"]["held_out_reset_seeds"] == [51_000_000, 51_000_001]
    assert record["tokenizer"] == loaded.config.resolved_tokenizer_name
    assert [p["step"] for p in record["held_out_curve"]] == [0, 2, 3]
    for group in ("target", "distractor"):
        g = record["held_out"][group]
        assert g["rows"] >= 1 and 0 <= g["top_patch_hit"] <= 1 and 0 <= g["iou"] <= 1 and 0 < g["chance"] < 0.5
    assert set(record["software"]) >= {"lerobot", "torch", "transformers"}


def _vlm_prefix(policy) -> str:
    return (
        "paligemma_with_expert.paligemma." if hasattr(policy.model, "paligemma_with_expert") else "vlm_with_expert.vlm."
    )


def test_the_tiny_vocabularies_differ_so_each_type_has_its_own_base(bases):
    """pi0's and pi05's tiny word tokenizers are different vocabularies (pi05's adds its prompt words and the
    state bins): one pretrained embedding table cannot serve both, hence one base per type."""
    sizes = {t: load_file(str(bases[t][0] / "model.safetensors")) for t in ("tag_pi0", "tag_pi05")}
    key = "model.paligemma_with_expert.paligemma.model.language_model.embed_tokens.weight"
    assert sizes["tag_pi0"][key].shape[0] < sizes["tag_pi05"][key].shape[0]
    assert bases["tag_pi0"][1]["tokenizer"] != bases["tag_pi05"][1]["tokenizer"]


def test_an_interrupted_pretraining_resumes_to_the_uninterrupted_result(tmp_path, scenes_dir):
    spec = toy_spec(steps=5)  # a checkpoint of the pretraining at steps 2, 4 and 5
    reference = pretrain("tag_pi0", spec, tmp_path / "reference", tmp_path / "reference_work", scenes_dir)

    class Stop(Exception):
        pass

    def stop_after_step_3(step: int) -> None:
        if step == 3:
            raise Stop

    work = tmp_path / "work"
    with pytest.raises(Stop):  # killed after step 3, its last checkpoint at step 2
        pretrain("tag_pi0", spec, tmp_path / "base", work, scenes_dir, on_step=stop_after_step_3)
    assert not (tmp_path / "base").exists()
    assert torch.load(work / "state.pt", weights_only=False)["step"] == 2

    steps = []
    resumed = pretrain("tag_pi0", spec, tmp_path / "base", work, scenes_dir, on_step=steps.append)
    assert steps == [3, 4, 5]  # continued from the saved step
    assert resumed["model_sha256"] == reference["model_sha256"]  # the same weights, bit for bit
    assert resumed["held_out_curve"] == reference["held_out_curve"]

    # a finished base is kept: a rerun trains nothing; another recipe at the same place is refused
    assert pretrain("tag_pi0", spec, tmp_path / "base", work, scenes_dir, on_step=steps.append) == resumed
    assert steps == [3, 4, 5]
    with pytest.raises(ValueError, match="another recipe"):
        pretrain("tag_pi0", toy_spec(steps=5, lr=1e-3), tmp_path / "base", work, scenes_dir)


def test_the_scene_seeds_are_disjoint_from_recording_and_evaluation():
    from lerobot_tag.experiment.cli import ExperimentConfig

    spec = PretrainSpec()
    assert spec.train_seeds.start >= 50_000_000 and spec.held_out_seeds.start >= spec.train_seeds.stop
    cfg = ExperimentConfig(base_checkpoint="bases/{policy_type}")
    for name, seeds in cfg.reserved_seeds.items():
        for ours in (spec.train_seeds, spec.held_out_seeds):
            assert not set(ours) & set(seeds), name
    assert cfg.reserved_seeds["evaluation"].start == cfg.eval_seed
    with pytest.raises(ValueError, match="keep them within"):
        PretrainSpec(seed=100_000)  # the experiment's evaluation scenes
    with pytest.raises(ValueError, match="overlap the held-out scenes"):
        PretrainSpec(seed=50_000_000, scenes=1_000_001)
    with pytest.raises(ValueError, match="overlap the evaluation"):
        ExperimentConfig(base_checkpoint="bases/{policy_type}", eval_seed=51_000_100)
    with pytest.raises(ValueError, match="overlap the recording"):
        ExperimentConfig(
            base_checkpoint="bases/{policy_type}", record_seed=49_999_990, num_episodes=10, eval_seed=60_000_000
        )
    # without a base checkpoint nothing is pretrained, so nothing is checked
    ExperimentConfig(eval_seed=51_000_100)


def test_metrics_on_hand_made_predictors():
    # two scenes of 4 patches; each scene named by its target (object 0) and by a distractor (object 1)
    target = torch.tensor([[1, 0, 0, 0], [0, 0, 1, 1]], dtype=torch.bool)
    distractor = torch.tensor([[0, 0, 0, 1], [1, 0, 0, 0]], dtype=torch.bool)
    covered = torch.stack([target[0], distractor[0], target[1], distractor[1]])
    names_target = torch.tensor([True, False, True, False])
    target_rows = torch.stack([target[0], target[0], target[1], target[1]])

    perfect = grounding_metrics(covered.float() * 10 - 5, covered, names_target, target_rows)
    for group in ("target", "distractor", "all"):
        assert perfect[group]["top_patch_hit"] == 1.0 and perfect[group]["iou"] == 1.0
    assert perfect["target"]["chance"] == pytest.approx((1 / 4 + 2 / 4) / 2)  # the named object's patch fraction
    assert perfect["distractor"]["chance"] == pytest.approx(1 / 4)
    assert perfect["distractor"]["top_patch_on_target"] == 0.0

    # text-blind: the same map whatever is named (here the target's): it hits only when the target is named
    blind = grounding_metrics(target_rows.float() * 10 - 5, covered, names_target, target_rows)
    assert blind["target"]["top_patch_hit"] == 1.0 and blind["distractor"]["top_patch_hit"] == 0.0
    assert blind["all"]["top_patch_hit"] == pytest.approx(float(names_target.float().mean()))
    assert blind["distractor"]["iou"] == 0.0 and blind["distractor"]["top_patch_on_target"] == 1.0

    # IoU at 0.5: half the predicted patches right
    half = grounding_metrics(torch.tensor([[3.0, 2.0, -1.0, -1.0]]), target[:1], torch.tensor([True]))
    assert half["target"]["iou"] == 0.5 and half["target"]["top_patch_hit"] == 1.0
    with pytest.raises(ValueError, match="at least one patch"):
        grounding_metrics(torch.zeros(1, 4), torch.zeros(1, 4, dtype=torch.bool), torch.tensor([True]))


def test_rows_name_a_block_of_their_scene_and_reach_the_front_image_tokens(scenes_dir):
    """The raw rows are what the env gives the policy, and the front camera's tokens come first in the prefix."""
    scenes = load_scenes(scenes_dir, ["nominal", "d6"], 50_000_000, 4, 64, "scenes")
    rows = raw_rows(scenes, np.array([1, 1]), np.array([0, 3]))
    assert rows["task"] == [scenes.instructions[1, 0], scenes.instructions[1, 3]] and rows["task"][0] != rows["task"][1]
    assert torch.equal(rows[FRONT][0], torch.from_numpy(scenes.front[1]).permute(2, 0, 1).float() / 255)


def test_the_train_stage_starts_each_run_from_the_base_and_records_it(tmp_path, bases):
    """lerobot-train --policy.path=<base> through the experiment's own train stage; the checkpoint names its base."""
    from policy.dataset_helpers import write_dataset  # tests/ is on sys.path (rootdir packages)

    from lerobot_tag.experiment import commands
    from lerobot_tag.experiment.cli import ExperimentConfig, TrainSpec, experiment

    base, record = bases["tag_pi0"]
    cfg = ExperimentConfig(
        output_dir=str(tmp_path / "out"),
        results_dir=str(tmp_path / "results"),
        stages=["pretrain", "train"],  # the base is finished: the pretrain stage keeps it
        base_checkpoint=str(base),
        pretrain=toy_spec(),
        seeds=[7],
        counterfactual_probs=[0.5],
        train=TrainSpec(steps=2, batch_size=4, save_freq=2, chunk_size=4, n_action_steps=4, num_workers=0),
    )
    assert cfg.train_args(cfg.runs[0])[0] == f"--policy.path={base}"
    assert not any(a.startswith(("--policy.type", "--policy.model_size")) for a in cfg.train_args(cfg.runs[0]))
    write_dataset(cfg.dataset_root, erased_storage="sidecar")
    experiment(cfg)

    done = commands.final_checkpoint(cfg.train_dir(cfg.runs[0]), 2)
    train_config = json.loads((done / "train_config.json").read_text())
    assert Path(train_config["policy"]["pretrained_path"]) == base and train_config["policy"]["model_size"] == "tiny"
    source = provenance.checkpoint(done, Path(cfg.output_dir))
    assert (
        source["base_checkpoint"]["sha256"]
        == record["model_sha256"]
        == provenance.sha256_file(base / "model.safetensors")
    )
    assert source["base_checkpoint"]["held_out"] == record["held_out"]

    # resuming that run from another start is refused, from random weights too
    other = {**source["base_checkpoint"], "sha256": "0" * 64}
    for start in (other, None):
        with pytest.raises(SystemExit, match="delete"):
            commands.check_base(cfg.train_dir(cfg.runs[0]), start)
    # a run whose base is not pretrained yet names the stage that makes it
    missing = ExperimentConfig(output_dir=str(tmp_path / "out2"), base_checkpoint=str(tmp_path / "none"))
    from lerobot_tag.experiment.cli import base_record

    with pytest.raises(SystemExit, match="run the pretrain stage first"):
        base_record(missing, missing.runs[0])
    with pytest.raises(ValueError, match="write {policy_type} in it"):
        ExperimentConfig(base_checkpoint="bases/one", policy_types=["tag_pi0", "tag_smolvla"])


@pytest.mark.parametrize("policy_type", TYPES)
def test_each_committed_base_loads_strictly_and_its_record_describes_it(policy_type):
    """checkpoints/grounded_bases/<type>: the weights its record hashes, strict loading into today's tiny size, and
    held-out grounding well above chance for naming a distractor (what it was kept for)."""
    base = Path(__file__).resolve().parents[2] / "checkpoints" / "grounded_bases" / policy_type
    if not (base / RECORD).is_file():
        pytest.skip(f"no committed base at {base}")
    record = json.loads((base / RECORD).read_text())
    assert record["policy_type"] == policy_type
    assert record["model_sha256"] == provenance.sha256_file(base / "model.safetensors")
    fresh = build_policy(policy_type, 64, init_seed=record["recipe"]["init_seed"])
    assert check_state_dict(fresh, load_file(str(base / "model.safetensors")), str(base), "tiny") == []
    registry.get(policy_type).policy_cls.from_pretrained(base)
    spec = PretrainSpec(**record["recipe"])
    assert record["fingerprint"] == spec.fingerprint(policy_type, record["image_size"])
    distractor = record["held_out"]["distractor"]
    assert distractor["top_patch_hit"] > 3 * distractor["chance"] and distractor["rows"] >= 100
