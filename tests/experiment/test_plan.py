from pathlib import Path

import pytest

from lerobot_tag.envs.settings import parse_setting
from lerobot_tag.experiment.cli import ExperimentConfig
from lerobot_tag.experiment.plan import Cell, EvalPlan, grid_cells
from lerobot_tag.reporting.layout import TrainRun


def test_parse_setting_combines_parts():
    s = parse_setting("lookalike+d6+noise")
    assert (s.task, s.num_distractors, s.perturbation) == ("reach_lookalike", 6, "noise")
    assert parse_setting("nominal").env_args(64) == [
        "--env.type=tag_clutter",
        "--env.task=reach",
        "--env.num_distractors=3",
        "--env.perturbation=none",
        "--env.image_size=64",
    ]


def test_setting_description_says_what_the_scenes_hold():
    assert parse_setting("d1").description.endswith("the target is red, green")
    lookalike = parse_setting("lookalike+noise").description
    assert lookalike.startswith("reach_lookalike: 3 look-alike distractors") and "names a size" in lookalike
    assert lookalike.endswith("`noise` perturbation")
    near = parse_setting("near")
    assert near.task == "reach_near" and "near colours first" in near.description
    assert near.description.endswith("the target is red, green, blue, yellow (the training words)")


def test_parse_setting_names_the_valid_parts():
    with pytest.raises(ValueError, match="Unknown setting part 'fog'.*lookalike"):
        parse_setting("d6+fog")


def test_grid_has_w1_once_and_every_guided_pair():
    cells = grid_cells([1.0, 1.25, 2.0], ["background", "erase"])
    assert [c.name for c in cells] == ["w1", "w1.25_background", "w1.25_erase", "w2_background", "w2_erase"]
    with pytest.raises(ValueError, match="Unknown uncond mode 'grey'"):
        grid_cells([1.25], ["grey"])


def test_cells_ask_the_env_for_the_stream_their_mode_reads():
    assert Cell(1.0, "erase").env_stream_args() == []  # w = 1 never reads the uncond image
    assert Cell(1.5, "black").env_stream_args() == []
    assert Cell(1.5, "erase").env_stream_args() == ["--env.erased=true", "--env.stream_cameras=[front]"]
    assert Cell(1.5, "gray_mask").env_stream_args()[0] == "--env.target_mask=true"
    assert Cell(1.5, "background").policy_args() == ["--policy.guidance_scale=1.5", "--policy.uncond_mode=background"]


def test_plan_runs_the_grid_only_where_asked_and_the_baseline_unguided():
    plan = EvalPlan(
        grid_settings=["nominal"],
        suite_settings=["d6", "nominal"],
        guidance_scales=[1, 1.25, 8],
        uncond_modes=["background", "black"],
        suite_scales=[1, 1.25],
    )
    tag = [(s.name, c.name) for s, c in plan.cells(TrainRun(0.1, 1))]
    assert tag == [
        ("nominal", "w1"),
        ("nominal", "w1.25_background"),
        ("nominal", "w1.25_black"),
        ("nominal", "w8_background"),
        ("nominal", "w8_black"),
        ("d6", "w1"),
        ("d6", "w1.25_background"),
    ]
    base = [(s.name, c.name) for s, c in plan.cells(TrainRun(0.0, 1))]
    assert base == [("nominal", "w1"), ("d6", "w1")]
    plan.guide_baseline = True
    assert len(plan.cells(TrainRun(0.0, 1))) == len(tag)


def test_config_keeps_evaluation_seeds_held_out():
    with pytest.raises(ValueError, match="overlaps the recording seeds"):
        ExperimentConfig(num_episodes=1000, eval_seed=1500)
    with pytest.raises(ValueError, match="Unknown stages"):
        ExperimentConfig(stages=["training"])
    cfg = ExperimentConfig(seeds=[1, 2], counterfactual_probs=[0.1, 0.0])
    assert [r.name for r in cfg.runs] == ["prob0.1_seed1", "prob0.1_seed2", "prob0_seed1", "prob0_seed2"]
    args = cfg.train_args(TrainRun(0.0, 2))
    assert "--policy.counterfactual_prob=0.0" in args and "--seed=2" in args


def test_policy_types_and_inpainted_counterfactuals_are_axes_of_the_config(tmp_path):
    cfg = ExperimentConfig(
        seeds=[1], counterfactual_probs=[0.1], policy_types=["tag_pi0", "tag_pi05"], output_dir=str(tmp_path)
    )
    assert [r.name for r in cfg.runs] == ["prob0.1_seed1", "tag_pi05_prob0.1_seed1"]  # tag_pi0 keeps its names
    assert "--policy.type=tag_pi05" in cfg.train_args(cfg.runs[1])
    assert cfg.dataset_root == cfg.recorded_root == tmp_path / "data" / "nominal"
    telea = ExperimentConfig(counterfactual_source="telea", output_dir=str(tmp_path))
    assert telea.recorded_root == tmp_path / "data" / "nominal"
    assert telea.dataset_root == tmp_path / "data" / "nominal_telea"
    assert f"--dataset.root={telea.dataset_root}" in telea.train_args(TrainRun(0.1, 1))
    with pytest.raises(ValueError, match="policy_types=.*tag_pi0"):
        ExperimentConfig(policy_types=["pi0"])
    with pytest.raises(ValueError, match="counterfactual_source='lama'"):
        ExperimentConfig(counterfactual_source="lama")
    assert Cell(1.25, "background").reads_background and not Cell(1.0, "background").reads_background
    assert not Cell(1.25, "erase").reads_background


def test_a_results_folder_pools_one_policy_type(tmp_path):
    import json

    from lerobot_tag.experiment.cells import load_cells

    for run, extra in (("prob0.1_seed1", {}), ("tag_pi05_prob0.1_seed1", {"policy_type": "tag_pi05"})):
        path = tmp_path / run / "d6" / "w1.json"
        path.parent.mkdir(parents=True)
        path.write_text(json.dumps({"run": run, **extra}))
    with pytest.raises(ValueError, match=r"several policy_types \(\['tag_pi0', 'tag_pi05'\]\)"):
        load_cells(tmp_path)


@pytest.mark.parametrize(
    "recipe", sorted(p.parent.name for p in Path(__file__).resolve().parents[2].glob("experiments/*/config.yaml"))
)
def test_every_committed_recipe_parses(recipe):
    """What ``--config_path`` reads: draccus refuses a key the config lacks, so a recipe that fails here fails
    for its users too."""
    import draccus

    path = Path(__file__).resolve().parents[2] / "experiments" / recipe / "config.yaml"
    with open(path) as f:
        cfg = draccus.load(ExperimentConfig, f)
    assert cfg.results_dir == f"experiments/{recipe}/results"
    if recipe in ("tag_clutter_10k_pi05", "tag_clutter_10k_smolvla"):  # the bases experiment's cells
        (policy_type,) = cfg.policy_types
        assert policy_type == "tag_" + recipe.rsplit("_", 1)[1]
        assert [r.name for r in cfg.runs][:2] == [f"{policy_type}_prob0.1_seed1", f"{policy_type}_prob0.1_seed2"]
        cells = cfg.eval.cells(cfg.runs[0])
        variants = [c for _, c in cells if c.guider]
        rule = [(s, c) for s, c in cells if not c.guider]
        # tag_pi05's guider sweep adds 4 guiders x 3 scales x 3 settings, and TAG's rule at w = 3 and 8 on lookalike
        sweep = recipe == "tag_clutter_10k_pi05"
        assert len(variants) == (4 * 3 * 3 if sweep else 0)
        assert len(rule) == 2 * (1 + 4 * 3) + 2 * 2 + (2 if sweep else 0)
        lookalike = {"w1", "w1.25_background"} | ({"w3_background", "w8_background"} if sweep else set())
        assert {c.name for s, c in rule if s.name == "lookalike"} == lookalike
        assert len(cfg.eval.cells(TrainRun(0.0, 1, policy_type))) == 4  # the baseline: w = 1 per setting
    with pytest.raises(ValueError, match="each key is a policy type"):
        ExperimentConfig(bases={"pi05": "x"})
