"""The env through LeRobot's own config and factory, and config validation."""

import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

from lerobot.envs.configs import EnvConfig
from lerobot.envs.factory import make_env, make_env_config
from lerobot.envs.utils import env_to_policy_features, preprocess_observation

import lerobot_tag  # noqa: F401  (registers tag_clutter)
from lerobot_tag import naming
from lerobot_tag.envs import INSTRUCTION_WORDS, TASKS, TagClutterEnvConfig, gym_id
from lerobot_tag.envs.tasks import instruction, parse_task, sample_layout


def test_registered_in_lerobot_and_gym():
    assert EnvConfig.get_choice_class("tag_clutter") is TagClutterEnvConfig
    for task in TASKS:
        assert gym_id(task) in gym.registry


def test_import_is_light():
    code = "import sys, lerobot_tag; assert 'mujoco' not in sys.modules, 'mujoco imported'"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_make_env_vector_obs_matches_features():
    cfg = make_env_config("tag_clutter", task="pick_place", erased=True, background=True, target_mask=True)
    vec = make_env(cfg, n_envs=2)["tag_clutter"][0]
    try:
        obs, info = vec.reset(seed=[0, 1])
        batch = preprocess_observation(obs)
        policy_features = env_to_policy_features(cfg)
        expected = {k for k in policy_features if k != "action"}
        assert set(batch) == expected
        for key, ft in policy_features.items():
            if key != "action":
                assert tuple(batch[key].shape[1:]) == tuple(ft.shape), key
        assert "observation.images.front_erased" in batch
        assert naming.target_mask_key("observation.images.wrist") in batch
        tasks = list(vec.call("task_description"))
        assert all(t.startswith("pick up the ") for t in tasks)
        assert list(vec.call("_max_episode_steps")) == [150, 150]
        *_, info = vec.step(np.zeros((2, 4), dtype=np.float32))
        for key in ("is_success", "wrong_object", "near_miss", "process_score"):
            assert key in info
    finally:
        vec.close()


def test_default_is_plain_and_fast():
    cfg = TagClutterEnvConfig()
    assert cfg.image_size == 96
    assert [k for k in cfg.features if k.startswith("pixels/")] == ["pixels/front", "pixels/wrist"]
    assert cfg.gym_kwargs["max_episode_steps"] == 60


@pytest.mark.parametrize(
    "kwargs, fix",
    [
        ({"task": "stack"}, "--env.task"),
        ({"num_distractors": 9}, "--env.num_distractors"),
        ({"image_size": 8}, "--env.image_size"),
        ({"stream_cameras": ["top"]}, "subset of"),
        ({"perturbation": "fog"}, "--env.perturbation"),
        ({"perturbation_strength": -1.0}, "in \\[0, 3\\]"),
        ({"episode_length": 0}, "must be positive"),
        ({"fps": 30}, "leave --env.fps unset"),
    ],
)
def test_bad_config_names_the_fix(kwargs, fix):
    with pytest.raises(ValueError, match=fix):
        TagClutterEnvConfig(**kwargs)


def test_instruction_words_cover_every_instruction():
    words = set(INSTRUCTION_WORDS)
    for task in TASKS:
        family, palette = parse_task(task)
        for seed in range(30):
            layout = sample_layout(np.random.default_rng(seed), family, 6, palette)
            assert set(instruction(family, layout.target).split()) <= words
            # The instruction names exactly one object in the scene.
            phrases = [o.phrase for o in layout.objects]
            assert phrases.count(layout.target.phrase) == 1


def test_policy_tiny_vocabulary_covers_instruction_words():
    from lerobot_tag.policies.common.tokenizer import TINY_VOCABULARY

    assert set(INSTRUCTION_WORDS) <= set(TINY_VOCABULARY)


def test_plain_gym_make_truncates_at_episode_length():
    env = gym.make(gym_id("reach"), episode_length=3, image_size=32)
    try:
        env.reset(seed=0)
        flags = [env.step(np.zeros(4, dtype=np.float32))[3] for _ in range(3)]
        assert flags == [False, False, True]
    finally:
        env.close()


def test_rendering_without_a_gl_backend_names_the_setting_that_fixes_it():
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY")}
    code = "from lerobot_tag.envs.env import TagClutterEnv\nTagClutterEnv(task='reach', image_size=32).reset(seed=0)"
    run = subprocess.run([sys.executable, "-c", code], check=False, env=env, capture_output=True, text=True)
    assert run.returncode != 0
    assert "RuntimeError: tag_clutter could not open an OpenGL context" in run.stderr
    assert "MUJOCO_GL=<unset>" in run.stderr and "set MUJOCO_GL=egl" in run.stderr
