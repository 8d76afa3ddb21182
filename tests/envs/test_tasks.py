"""Plain-scene palettes: which colours appear and which can be the target."""

import numpy as np
import pytest

from lerobot_tag.envs.tasks import COLORS, MAX_DISTRACTORS, PLAIN_TARGET_COLORS, sample_objects


@pytest.mark.parametrize("n_distractors", range(MAX_DISTRACTORS + 1))
def test_plain_scene_uses_first_colours_and_a_trained_target(n_distractors):
    rng = np.random.default_rng(0)
    names = list(COLORS)
    scene_colours = set(names[: n_distractors + 1])
    allowed_targets = set(names[: min(n_distractors + 1, PLAIN_TARGET_COLORS)])
    targets = set()
    for _ in range(200):
        objects = sample_objects(rng, n_distractors, lookalike=False)
        colours = [o.color for o in objects]
        assert len(colours) == len(set(colours)) == n_distractors + 1
        assert set(colours) == scene_colours
        assert objects[0].color in allowed_targets
        targets.add(objects[0].color)
    # Every allowed target is drawn, so the restriction does not collapse to one colour.
    assert targets == allowed_targets
