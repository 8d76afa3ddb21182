"""Plain-scene palettes: which colours appear and which can be the target."""

import numpy as np
import pytest

from lerobot_tag.envs.tasks import (
    COLORS,
    MAX_DISTRACTORS,
    NEAR_COLORS,
    PLAIN_TARGET_COLORS,
    parse_task,
    sample_objects,
)


@pytest.mark.parametrize("n_distractors", range(MAX_DISTRACTORS + 1))
def test_plain_scene_uses_first_colours_and_a_trained_target(n_distractors):
    rng = np.random.default_rng(0)
    names = list(COLORS)
    scene_colours = set(names[: n_distractors + 1])
    allowed_targets = set(names[: min(n_distractors + 1, PLAIN_TARGET_COLORS)])
    targets = set()
    for _ in range(200):
        objects = sample_objects(rng, n_distractors, "distinct")
        colours = [o.color for o in objects]
        assert len(colours) == len(set(colours)) == n_distractors + 1
        assert set(colours) == scene_colours
        assert objects[0].color in allowed_targets
        targets.add(objects[0].color)
    # Every allowed target is drawn, so the restriction does not collapse to one colour.
    assert targets == allowed_targets


@pytest.mark.parametrize("n_distractors", [2, 3, 6])
def test_near_scene_puts_near_colours_first_and_names_a_trained_colour(n_distractors):
    rng = np.random.default_rng(1)
    trained = list(COLORS)[:PLAIN_TARGET_COLORS]
    targets = set()
    for _ in range(200):
        objects = sample_objects(rng, n_distractors, "near")
        colours = [o.color for o in objects]
        assert len(colours) == len(set(colours)) == n_distractors + 1
        assert all(o.size is None for o in objects)  # one size: the instruction names no size
        target = colours[0]
        assert target in trained
        assert set(colours[1:3]) == set(NEAR_COLORS[target])  # the two look-alikes come first
        targets.add(target)
    assert targets == set(trained)


def test_parse_task_names_the_palette():
    assert parse_task("reach") == ("reach", "distinct")
    assert parse_task("pick_place_near") == ("pick_place", "near")
    assert parse_task("reach_lookalike") == ("reach", "lookalike")
    with pytest.raises(ValueError, match="reach_near"):
        parse_task("reach_far")
    with pytest.raises(ValueError, match="palette"):
        sample_objects(np.random.default_rng(0), 3, "far")
