"""The scripted expert solves every task from the simulator state, with DART noise on."""

import numpy as np
import pytest

from lerobot_tag.envs import TASKS
from lerobot_tag.envs.expert import ScriptedExpert, run_expert_episode

N_EPISODES = 20


@pytest.mark.parametrize("task", TASKS)
def test_expert_success_rate(make_tag_env, task):
    # The hardest clutter (6 distractors); 32 px because pixels play no part here.
    env = make_tag_env(task=task, num_distractors=6, image_size=32)
    results = [run_expert_episode(env, seed=seed) for seed in range(N_EPISODES)]
    success = np.mean([r["is_success"] for r in results])
    assert success >= 0.95, f"{task}: expert success {success:.0%} < 95%"
    assert not any(r["wrong_object"] for r in results if r["is_success"] and task.startswith("reach"))
    assert all(r["process_score"] == 1.0 for r in results if r["is_success"])


def test_dart_noise_is_seeded_and_records_clean_actions(make_tag_env):
    env = make_tag_env(task="pick_place", image_size=32)
    env.reset(seed=0)
    a, b = ScriptedExpert(env, seed=7), ScriptedExpert(env, seed=7)
    # Same state each call: the clean action repeats, the noise does not (clipping may hide some draws).
    pairs_a = [a.act() for _ in range(5)]
    pairs_b = [b.act() for _ in range(5)]
    for (clean_a, noisy_a), (clean_b, noisy_b) in zip(pairs_a, pairs_b, strict=True):
        np.testing.assert_array_equal(noisy_a, noisy_b)
        np.testing.assert_array_equal(clean_a, clean_b)
        assert clean_a[3] == noisy_a[3]  # the gripper command is never perturbed
    assert any(not np.array_equal(clean, noisy) for clean, noisy in pairs_a)
    quiet = ScriptedExpert(env, noise_std=0.0, seed=7)
    clean_q, noisy_q = quiet.act()
    np.testing.assert_array_equal(clean_q, noisy_q)


def _grasped_by_contact_loop(env) -> np.ndarray:
    """grasped() as the plain loop over the active contacts it was written as."""
    touch = np.zeros((len(env.ids.object_geoms), 2), dtype=bool)
    blocks = {int(g): i for i, g in enumerate(env.ids.object_geoms)}
    fingers = {int(g): k for k, g in enumerate(env.ids.finger_geoms)}
    for c in env.data.contact[: env.data.ncon]:
        for a, b in ((int(c.geom1), int(c.geom2)), (int(c.geom2), int(c.geom1))):
            if a in blocks and b in fingers:
                touch[blocks[a], fingers[b]] = True
    return touch.all(axis=1)


def test_grasped_matches_the_contact_loop_through_expert_grasps(make_tag_env):
    env = make_tag_env(task="pick_place", num_distractors=3, image_size=32)
    expert, held = ScriptedExpert(env), 0
    for seed in range(2):
        env.reset(seed=seed)
        expert.reset(seed)
        for _ in range(120):
            np.testing.assert_array_equal(env.grasped(), _grasped_by_contact_loop(env))
            held += int(env.grasped()[0])
            *_, terminated, truncated, _ = env.step(expert.act()[1])
            if terminated or truncated:
                break
    assert held > 10  # the expert's grasps were among the states compared
