import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np
import pytest

from lerobot_tag.envs.env import TagClutterEnv


@pytest.fixture
def make_tag_env():
    """Build TagClutterEnvs and close them (and their renderers) after the test."""
    made: list[TagClutterEnv] = []

    def _make(**kwargs) -> TagClutterEnv:
        env = TagClutterEnv(**kwargs)
        made.append(env)
        return env

    yield _make
    for env in made:
        env.close()


def seeded_actions(seed: int, n: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, size=(n, 4)).astype(np.float32)
