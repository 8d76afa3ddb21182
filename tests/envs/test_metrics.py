"""Grounding metrics: going to a distractor, closing on nothing, process score."""

import json

import numpy as np

from lerobot_tag.envs.env import ACTION_SCALE
from lerobot_tag.envs.metrics import summarize


def _drive_to(env, xyz, grip=1.0, max_steps=150):
    info, terminated = {}, False
    for _ in range(max_steps):
        delta = np.clip((np.asarray(xyz) - env.grip_pos()) / ACTION_SCALE, -1, 1)
        _, _, terminated, _, info = env.step(np.array([*delta, grip], dtype=np.float32))
        if terminated or np.linalg.norm(np.asarray(xyz) - env.grip_pos()) < 0.004:
            break
    return info, terminated


def test_reaching_a_distractor_is_wrong_object(make_tag_env, tmp_path):
    log = tmp_path / "m.jsonl"
    env = make_tag_env(task="reach", num_distractors=3, image_size=32, metrics_path=str(log))
    env.reset(seed=2)
    d = env.object_positions()[1]
    info, terminated = _drive_to(env, [d[0], d[1], 0.53])
    assert not info["wrong_object"]
    info, terminated = _drive_to(env, [d[0], d[1], d[2] + env.object_half_sizes()[1] + 0.02])
    assert terminated and info["wrong_object"] and not info["is_success"]
    row = json.loads(log.read_text().splitlines()[-1])
    assert row["wrong_object"] and row["instruction"] == env.task_description
    assert summarize(str(log))["pc_wrong_object"] == 100.0


def test_closing_beside_the_target_is_near_miss(make_tag_env):
    env = make_tag_env(task="pick_place", num_distractors=0, image_size=32)
    env.reset(seed=4)
    t = env.object_positions()[0]
    h = env.object_half_sizes()[0]
    side = [t[0] + h + 0.02, t[1], 0.5]
    _drive_to(env, side)
    _drive_to(env, [side[0], side[1], t[2] + 0.005])  # fingertips just off the table, so they close freely
    info = {}
    for _ in range(8):
        _, _, _, _, info = env.step(np.array([0, 0, 0, -1.0], dtype=np.float32))
    assert info["near_miss"] and not info["is_success"] and not info["wrong_object"]
    assert 0.0 <= info["process_score"] < 0.5


def test_reward_sums_to_process_score(make_tag_env):
    from lerobot_tag.envs.expert import ScriptedExpert

    env = make_tag_env(task="pick_place", num_distractors=2, image_size=32)
    env.reset(seed=1)
    expert, total, scores = ScriptedExpert(env, seed=1), 0.0, []
    for _ in range(env.episode_length):
        _, noisy = expert.act()
        _, reward, terminated, _, info = env.step(noisy)
        total += reward
        scores.append(info["process_score"])
        if terminated:
            break
    assert info["is_success"]
    assert np.all(np.diff(scores) >= 0) and scores[-1] == 1.0
    assert abs(total - scores[-1]) < 1e-9
