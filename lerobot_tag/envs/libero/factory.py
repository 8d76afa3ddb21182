"""Vector envs of ``TagLiberoEnv``, shaped as LeRobot's ``create_libero_envs`` returns them.

LeRobot's factory names its env class inside a closure, so it cannot build a subclass; this one
mirrors it (one vec env per task, ``{suite: {task_id: vec_env}}``, ``episode_index`` per sub-env,
the lazy async env for workers) and reuses LeRobot's suite and task-id validation.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any

import gymnasium as gym

from lerobot.envs.libero import _get_suite, _select_task_ids
from lerobot.envs.utils import _LazyAsyncVectorEnv, parse_camera_names

from .env import TagLiberoEnv


def create_tag_libero_envs(
    task: str,
    n_envs: int,
    gym_kwargs: dict[str, Any] | None = None,
    camera_name: str | Sequence[str] = "agentview_image,robot0_eye_in_hand_image",
    init_states: bool = True,
    env_cls: Callable | None = None,
    control_mode: str = "relative",
    episode_length: int | None = None,
    camera_name_mapping: dict[str, str] | None = None,
    is_libero_plus: bool = False,
) -> dict[str, dict[int, Any]]:
    if env_cls is None or not callable(env_cls):
        raise ValueError("env_cls must be a callable that wraps a list of environment factory callables.")
    if not isinstance(n_envs, int) or n_envs <= 0:
        raise ValueError(f"n_envs must be a positive int; got {n_envs}.")
    gym_kwargs = dict(gym_kwargs or {})
    task_ids_filter = gym_kwargs.pop("task_ids", None)
    camera_names = parse_camera_names(camera_name)
    suite_names = [s.strip() for s in str(task).split(",") if s.strip()]
    if not suite_names:
        raise ValueError("`task` must contain at least one LIBERO suite name.")

    out: dict[str, dict[int, Any]] = defaultdict(dict)
    for suite_name in suite_names:
        suite = _get_suite(suite_name)
        cached: tuple | None = None  # every task of a suite has the same spaces: probe once
        for tid in _select_task_ids(len(suite.tasks), task_ids_filter):
            fns = [
                partial(
                    TagLiberoEnv,
                    task_suite=suite,
                    task_id=tid,
                    task_suite_name=suite_name,
                    camera_name=camera_names,
                    init_states=init_states,
                    episode_length=episode_length,
                    episode_index=episode_index,
                    n_envs=n_envs,
                    control_mode=control_mode,
                    camera_name_mapping=camera_name_mapping,
                    is_libero_plus=is_libero_plus,
                    **gym_kwargs,
                )
                for episode_index in range(n_envs)
            ]
            if env_cls is gym.vector.AsyncVectorEnv:
                lazy = _LazyAsyncVectorEnv(fns, *(cached or (None, None, None)))
                cached = cached or (lazy.observation_space, lazy.action_space, lazy.metadata)
                out[suite_name][tid] = lazy
            elif env_cls is gym.vector.SyncVectorEnv:
                out[suite_name][tid] = gym.vector.SyncVectorEnv(fns, autoreset_mode=gym.vector.AutoresetMode.NEXT_STEP)
            else:
                out[suite_name][tid] = env_cls(fns)
    return {suite: dict(tasks) for suite, tasks in out.items()}
