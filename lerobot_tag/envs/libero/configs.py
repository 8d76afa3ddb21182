"""LeRobot ``EnvConfig`` for ``--env.type=tag_libero``: LeRobot's ``libero`` config plus TAG's streams.

A subclass, not a copy: suites, tasks, cameras, state, action space, env processors (the 180-degree
flip of every ``observation.images.*`` key, so the streams are turned exactly like their camera) and
the success signal are LeRobot's. Importing this module needs no LIBERO; the env module (which
imports ``libero``) is loaded only by :meth:`TagLiberoEnvConfig.create_envs`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig, LiberoEnv
from lerobot.utils.constants import OBS_IMAGES

from ... import naming
from ..tasks import validate_perturbation

# LeRobot's LiberoEnv names its cameras through this mapping unless --env.camera_name_mapping says otherwise.
DEFAULT_CAMERA_NAME_MAPPING = {"agentview_image": "image", "robot0_eye_in_hand_image": "image2"}
STREAM_FLAGS = (
    (naming.Stream.ERASED, "erased"),
    (naming.Stream.BACKGROUND, "background"),
    (naming.Stream.TARGET_MASK, "target_mask"),
)


def check_perturbation(perturbation: str, strength: float, init_states: bool, cameras: list[str]) -> frozenset[str]:
    """tag_libero's perturbation suites; raises naming the bad option and its fix (the config and the env)."""
    suites = validate_perturbation(perturbation, strength)
    if "layout" in suites and not init_states:
        raise ValueError(
            "perturbation=layout jitters the init state LeRobot sets, and --env.init_states=false sets none "
            "(LIBERO's own placement sampler then lays the objects out): use --env.init_states=true or drop layout."
        )
    if "camera" in suites and "agentview_image" not in cameras:
        raise ValueError(
            f"perturbation=camera moves the agentview camera, which --env.camera_name={','.join(cameras)} does not "
            "render: add agentview_image to --env.camera_name or drop camera."
        )
    return suites


@EnvConfig.register_subclass("tag_libero")
@dataclass
class TagLiberoEnvConfig(LiberoEnv):
    """LeRobot's LIBERO env with exact counterfactual streams for ``stream_cameras``.

    ``background``: every movable bddl object and the robot hidden (the pedestal and the fixtures stay),
    rendered once per episode for a fixed camera, every step for a camera that moves. ``erased``: the
    current frame with the task's goal objects hidden. ``target_mask``: their pixels (uint8 0/255, three
    channels). ``stream_cameras`` are the policy-side camera names (``image`` is the agentview camera,
    ``image2`` the wrist camera, under LeRobot's default mapping).

    ``perturbation``: none | camera | lighting | texture | noise | layout | all, or a comma-separated list,
    redrawn every episode from its seed at ``perturbation_strength`` (docs/libero.md, "Perturbations").

    ``metrics_path``: a JSONL file each finished episode appends a line to (suite, task id, the init state it
    started from, its reset seed, steps, success, ``rollout_start``); lerobot-eval's ``eval_info.json`` names
    an episode by its seed only, and LeRobot's env moves to the next init state at every reset.
    """

    erased: bool = False
    background: bool = False
    target_mask: bool = False
    stream_cameras: list[str] = field(default_factory=lambda: ["image"])
    perturbation: str = "none"
    perturbation_strength: float = 1.0
    metrics_path: str | None = None

    def __post_init__(self):
        super().__post_init__()
        check_perturbation(self.perturbation, self.perturbation_strength, self.init_states, list(self.camera_names))
        unknown = [c for c in self.stream_cameras if c not in self.camera_names.values()]
        if unknown or not self.stream_cameras:
            raise ValueError(
                f"stream_cameras={list(self.stream_cameras)} is invalid; use a non-empty subset of "
                f"{list(self.camera_names.values())} (the names LeRobot gives the cameras of --env.camera_name)."
            )
        img = PolicyFeature(type=FeatureType.VISUAL, shape=(self.observation_height, self.observation_width, 3))
        for key in self.stream_keys:
            self.features[f"pixels/{key}"] = img
            self.features_map[f"pixels/{key}"] = f"{OBS_IMAGES}.{key}"

    @property
    def camera_names(self) -> dict[str, str]:
        """Raw robosuite observation name -> the name LeRobot gives it, for the cameras of ``camera_name``."""
        mapping = self.camera_name_mapping or DEFAULT_CAMERA_NAME_MAPPING
        raw = [c.strip() for c in self.camera_name.split(",") if c.strip()]
        return {c: mapping.get(c, c) for c in raw}

    @property
    def enabled_streams(self) -> list[naming.Stream]:
        return [s for s, flag in STREAM_FLAGS if getattr(self, flag)]

    @property
    def stream_keys(self) -> list[str]:
        """Keys the streams add to ``obs['pixels']``: each enabled stream of each stream camera."""
        return [naming.stream_key(c, s) for c in self.stream_cameras for s in self.enabled_streams]

    @property
    def gym_kwargs(self) -> dict:
        return {
            **super().gym_kwargs,
            "erased": self.erased,
            "background": self.background,
            "target_mask": self.target_mask,
            "stream_cameras": tuple(self.stream_cameras),
            "perturbation": self.perturbation,
            "perturbation_strength": self.perturbation_strength,
            "metrics_path": self.metrics_path,
        }

    def create_envs(self, n_envs: int, use_async_envs: bool = False):
        from lerobot.envs.configs import _make_vec_env_cls

        from .factory import create_tag_libero_envs  # imports libero

        if self.task is None:
            raise ValueError("tag_libero needs a suite; pass e.g. --env.task=libero_10.")
        return create_tag_libero_envs(
            task=self.task,
            n_envs=n_envs,
            camera_name=self.camera_name,
            init_states=self.init_states,
            gym_kwargs=self.gym_kwargs,
            env_cls=_make_vec_env_cls(use_async_envs, n_envs),
            control_mode=self.control_mode,
            episode_length=self.episode_length,
            camera_name_mapping=self.camera_name_mapping,
            is_libero_plus=self.is_libero_plus,
        )
