"""Which episode a tag_libero reset starts: LeRobot's env sets init state ``init_state_id`` and then advances it by
the number of sub-envs, so the seed alone does not name an episode. The env's ``info`` and its ``metrics_path``
rows say which init state each episode started from (libero_object task 0, built offline)."""

import json

import numpy as np
import pytest

pytest.importorskip("libero.libero")

from lerobot.envs.utils import NEW_ROLLOUT_OPTION  # noqa: E402

SUITE, SIZE, STEPS = "libero_object", 32, 2
ACTION = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0])


@pytest.mark.slow
def test_info_and_metrics_name_the_init_state_each_episode_started_from(tmp_path):
    from lerobot.envs.libero import _get_suite

    from lerobot_tag.envs.libero.env import TagLiberoEnv

    metrics = tmp_path / "metrics.jsonl"
    env = TagLiberoEnv(
        _get_suite(SUITE),
        0,
        SUITE,
        observation_height=SIZE,
        observation_width=SIZE,
        obs_type="pixels_agent_pos",
        episode_index=1,  # the second of two sub-envs: init states 1, 3, 5, ...
        n_envs=2,
        num_steps_wait=0,  # no settle step: the state after the reset is the init state itself
        episode_length=STEPS,
        metrics_path=str(metrics),
    )
    seen = []
    try:
        for n, seed in enumerate((7, 7, 8)):  # the same seed twice: two episodes all the same
            options = {NEW_ROLLOUT_OPTION: True} if n < 2 else None  # the last as a vector env's autoreset
            _, info = env.reset(seed=seed, options=options)
            state = env._env.env.sim.get_state().flatten()
            np.testing.assert_array_equal(state, env._init_states[info["init_state_id"]])
            for _ in range(STEPS):
                *_, step_info = env.step(ACTION)
                assert step_info["init_state_id"] == info["init_state_id"]
            seen.append(info["init_state_id"])
    finally:
        env.close()
    assert seen == [1, 3, 5]
    rows = [json.loads(line) for line in metrics.read_text().splitlines()]
    assert [r["init_state_id"] for r in rows] == [1, 3, 5]
    assert [r["seed"] for r in rows] == [7, 7, 8] and [r["rollout_start"] for r in rows] == [True, True, False]
    assert all(r["suite"] == SUITE and r["task_id"] == 0 and r["steps"] == STEPS for r in rows)
    assert all(r["episode_index"] == 1 and r["is_success"] is False for r in rows)


def test_without_init_states_the_id_is_minus_one():
    from lerobot_tag.envs.libero.env import TagLiberoEnv

    env = TagLiberoEnv.__new__(TagLiberoEnv)  # the rule alone, no scene built
    env.init_states, env._init_states = False, None
    assert env._next_init_state_id() == -1
    env.init_states, env._init_states, env.init_state_id = True, np.zeros((50, 3)), 53
    assert env._next_init_state_id() == 3
