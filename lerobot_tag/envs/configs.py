"""LeRobot ``EnvConfig`` for ``--env.type=tag_clutter``.

Light on purpose: importing it (which ``import lerobot_tag`` does) pulls in no MuJoCo and renders
nothing; the env is built by gymnasium from an entry-point string.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_IMAGES, OBS_STATE

from .. import naming
from .inpainted_background import check_background_source
from .tasks import ACTION_DIM, CAMERAS, DEFAULT_EPISODE_LENGTH, FPS, STATE_DIM, parse_task, validate_options

GYM_NAMESPACE = "tag_clutter"


def gym_id(task: str) -> str:
    return f"{GYM_NAMESPACE}/{task}"


@EnvConfig.register_subclass("tag_clutter")
@dataclass
class TagClutterEnvConfig(EnvConfig):
    """Find the instructed block among look-alike distractors (Fetch arm, MuJoCo, CPU rendering).

    ``task``: reach | pick_place, alone (distinct colours) or with ``_near`` (the target's near colours
    around it) or ``_lookalike`` (near colours and sizes, named in the instruction). Counterfactual streams
    (``erased``, ``background``, ``target_mask``) are off unless asked for; they are rendered for
    ``stream_cameras``. ``perturbation``: none | camera | lighting | texture | noise | layout | all
    (or a comma-separated list). ``metrics_path``: a JSONL file each episode appends its
    grounding metrics to (lerobot-eval itself aggregates only success and reward).
    """

    # reach | pick_place, each also with _near (near colours around the target) or _lookalike (near colours and
    # sizes, the size named in the instruction): reach_near, pick_place_lookalike, ...
    task: str | None = "reach"
    fps: int = FPS  # control rate (40 ms steps); fixed, leave it unset
    episode_length: int | None = None  # steps before the episode is cut; None: 60 for reach, 150 for pick_place
    num_distractors: int = 3  # blocks besides the target, 0 to 6
    image_size: int = 96  # side of every (square) camera image and stream, in pixels (32 to 640)
    erased: bool = False  # render the <camera>_erased stream: the frame with the target erased
    background: bool = False  # render the <camera>_background stream: the scene without movable objects and robot
    target_mask: bool = False  # render the <camera>_target_mask stream: the target's pixels
    stream_cameras: list[str] = field(default_factory=lambda: list(CAMERAS))  # cameras the streams are rendered for
    # none | camera | lighting | texture | noise | layout | all, or a comma-separated list of them
    perturbation: str = "none"
    perturbation_strength: float = 1.0  # scales the perturbations (1: their nominal ranges; layout caps at 1), 0 to 3
    # The background stream: "render" (exact: movable objects and robot hidden) or "telea" / "ns" (the first
    # frame with them inpainted by OpenCV, as a real robot's background is made; see inpainted_background.py).
    background_source: str = "render"
    # A JSONL file each episode appends its grounding metrics to (lerobot-eval itself aggregates only success and
    # reward); None: not written.
    metrics_path: str | None = None
    # Set from the options above (the env's observation and action features); a value given here is replaced.
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    # Set from the options above (env observation key -> LeRobot feature key); a value given here is replaced.
    features_map: dict[str, str] = field(default_factory=dict)
    # Declared again only to document them (same defaults as LeRobot's EnvConfig):
    max_parallel_tasks: int = 1  # lerobot-eval: tasks evaluated at once (tag_clutter is one task)
    disable_env_checker: bool = True  # lerobot-eval: skip gymnasium's env checker (the recorder always skips it)

    def __post_init__(self):
        if self.task is None:
            raise ValueError("tag_clutter needs a task; pass --env.task=reach (or pick_place, *_near, *_lookalike).")
        validate_options(
            self.task,
            self.num_distractors,
            self.image_size,
            self.stream_cameras,
            self.perturbation,
            self.perturbation_strength,
            self.episode_length,
        )
        check_background_source(self.background_source)
        if self.fps != FPS:
            raise ValueError(f"tag_clutter runs at {FPS} fps (40 ms control steps); leave --env.fps unset.")
        img = PolicyFeature(type=FeatureType.VISUAL, shape=(self.image_size, self.image_size, 3))
        self.features = {
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(ACTION_DIM,)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(STATE_DIM,)),
        }
        self.features_map = {ACTION: ACTION, "agent_pos": OBS_STATE}
        for key in self.pixel_keys:
            self.features[f"pixels/{key}"] = img
            self.features_map[f"pixels/{key}"] = f"{OBS_IMAGES}.{key}"

    @property
    def pixel_keys(self) -> list[str]:
        """Keys of ``obs['pixels']``: the cameras, then each enabled stream of each stream camera."""
        enabled = [
            s
            for s, on in (
                (naming.Stream.ERASED, self.erased),
                (naming.Stream.BACKGROUND, self.background),
                (naming.Stream.TARGET_MASK, self.target_mask),
            )
            if on
        ]
        return list(CAMERAS) + [naming.stream_key(c, s) for c in self.stream_cameras for s in enabled]

    @property
    def max_episode_steps(self) -> int:
        family, _ = parse_task(self.task)
        return self.episode_length or DEFAULT_EPISODE_LENGTH[family]

    @property
    def package_name(self) -> str:
        return "lerobot_tag.envs"

    @property
    def gym_id(self) -> str:
        return gym_id(self.task)

    @property
    def gym_kwargs(self) -> dict:
        return {
            "num_distractors": self.num_distractors,
            "image_size": self.image_size,
            "erased": self.erased,
            "background": self.background,
            "target_mask": self.target_mask,
            "stream_cameras": tuple(self.stream_cameras),
            "perturbation": self.perturbation,
            "perturbation_strength": self.perturbation_strength,
            "background_source": self.background_source,
            "episode_length": self.max_episode_steps,
            "metrics_path": self.metrics_path,
            "max_episode_steps": self.max_episode_steps,
        }
