"""tag_libero without LIBERO: the config registers and parses, and the target rule reads the bddl goal.

These run in both venvs; the main one has no ``libero`` package at all."""

import subprocess
import sys
from dataclasses import dataclass

import draccus
import pytest

from lerobot.envs.configs import EnvConfig, LiberoEnv

from lerobot_tag.envs.libero import TagLiberoEnvConfig
from lerobot_tag.envs.libero.scene import goal_targets, resolve_name


def test_importing_lerobot_tag_imports_no_libero():
    code = "import sys, lerobot_tag; assert not any(m.split('.')[0] in ('libero', 'robosuite') for m in sys.modules)"
    subprocess.run([sys.executable, "-c", code], check=True, timeout=300)


@dataclass
class Cli:
    env: EnvConfig  # as lerobot-eval's config holds it


def test_cli_parses_tag_libero_with_streams():
    args = [
        "--env.type=tag_libero",
        "--env.task=libero_10",
        "--env.background=true",
        "--env.erased=true",
        "--env.stream_cameras=[image,image2]",
    ]
    env = draccus.parse(Cli, args=args).env
    assert isinstance(env, TagLiberoEnvConfig) and isinstance(env, LiberoEnv)
    assert env.stream_keys == ["image_erased", "image_background", "image2_erased", "image2_background"]
    assert env.features_map["pixels/image2_erased"] == "observation.images.image2_erased"
    assert env.gym_kwargs["stream_cameras"] == ("image", "image2") and env.gym_kwargs["control_freq"] == 20
    assert type(env.get_env_processors()[0].steps[0]).__name__ == "LiberoProcessorStep"


def test_defaults_add_nothing_to_lerobots_libero_config():
    ours, theirs = TagLiberoEnvConfig(), LiberoEnv()
    assert ours.features == theirs.features and ours.features_map == theirs.features_map
    assert ours.stream_keys == [] and ours.task == theirs.task == "libero_10"


def test_unknown_stream_camera_names_the_choices():
    with pytest.raises(ValueError, match=r"\['image', 'image2'\]"):
        TagLiberoEnvConfig(background=True, stream_cameras=["agentview"])


@pytest.mark.parametrize(
    ("goal", "expected"),
    [
        ([["in", "alphabet_soup_1", "basket_1_contain_region"]], ["alphabet_soup_1"]),
        (
            [["in", "alphabet_soup_1", "basket_1_contain_region"], ["in", "tomato_sauce_1", "basket_1_contain_region"]],
            ["alphabet_soup_1", "tomato_sauce_1"],
        ),  # two-object goals erase both
        ([["turnon", "flat_stove_1"], ["on", "moka_pot_1", "flat_stove_1_cook_region"]], ["moka_pot_1"]),
        ([["open", "wooden_cabinet_1_middle_region"]], ["wooden_cabinet_1"]),  # nothing moved: the fixture
        ([["on", "plate_1", "main_table_stove_front_region"]], ["plate_1"]),
    ],
)
def test_goal_targets(goal, expected):
    objects = ["alphabet_soup_1", "tomato_sauce_1", "basket_1", "moka_pot_1", "plate_1"]
    assert goal_targets(goal, objects, ["flat_stove_1", "wooden_cabinet_1", "main_table"]) == expected


def test_resolve_name_prefers_the_longest_owner():
    assert resolve_name("plate_12_region", ["plate_1", "plate_12"]) == "plate_12"
    assert resolve_name("floor", ["plate_1"]) is None
