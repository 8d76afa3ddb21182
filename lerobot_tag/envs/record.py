"""``lerobot-tag-record``: scripted-expert demonstrations as a LeRobotDataset v3.

    lerobot-tag-record --env.task=reach --num_episodes=100 --root=data/tag_reach

Writes through LeRobot's own API (``LeRobotDataset.create`` / ``add_frame`` / ``save_episode`` /
``finalize``): cameras and their ``_erased`` / ``_background`` streams as videos, ``_target_mask``
as images, the instruction as the frame's task, stats computed by LeRobot. Episode ``i`` uses seed
``seed + i``, so ``--resume=true`` continues an interrupted run with the same episodes it would
have recorded. The recorded action is the expert's clean action; the executed one carries DART
noise. Failed expert episodes are dropped (and their seeds skipped) unless ``--keep_failures``.
"""

import logging
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from lerobot.configs import parser
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import ACTION, OBS_IMAGES, OBS_STATE
from tqdm import tqdm

from .. import naming
from .configs import TagClutterEnvConfig

logger = logging.getLogger(__name__)
STATE_NAMES = ["x", "y", "z", "gripper_opening"]
ACTION_NAMES = ["dx", "dy", "dz", "grip"]
STREAM_STORAGES = ("image", "video")


@dataclass
class RecordConfig:
    env: TagClutterEnvConfig = field(default_factory=TagClutterEnvConfig)
    root: str | None = None  # local folder of the dataset (default: $HF_LEROBOT_HOME/<repo_id>)
    repo_id: str | None = None  # default: local/tag_clutter_<task>
    num_episodes: int = 50
    seed: int = 0
    noise_std: float = 0.3  # DART noise on the executed xyz action (action units)
    # Record every counterfactual stream (erased, background, target mask) of --env.stream_cameras.
    # False: record what the --env.erased / --env.background / --env.target_mask flags say.
    counterfactual: bool = True
    # How the erased and background streams are stored. LeRobot decodes every stored stream for
    # every training sample, whether or not the swap uses it: "image" (PNG) frames decode in
    # microseconds at these sizes, "video" (AV1, like the cameras) is smaller on disk but a seek and
    # decode per sample. Target masks are always PNG (exact).
    stream_storage: str = "image"
    keep_failures: bool = False
    max_attempts_factor: float = 1.5  # give up after num_episodes * factor seeds
    resume: bool = False
    overwrite: bool = False
    push_to_hub: bool = False
    private: bool = False

    def __post_init__(self):
        if self.num_episodes < 1:
            raise ValueError(f"num_episodes={self.num_episodes} must be at least 1.")
        if self.noise_std < 0:
            raise ValueError(f"noise_std={self.noise_std} must be >= 0 (0 records the noiseless expert).")
        if self.stream_storage not in STREAM_STORAGES:
            raise ValueError(
                f"stream_storage={self.stream_storage!r} is unknown; use --stream_storage with one of "
                f"{list(STREAM_STORAGES)}."
            )
        if self.resume and self.overwrite:
            raise ValueError("--resume and --overwrite exclude each other; pick one.")
        if self.repo_id is None:
            self.repo_id = f"local/tag_clutter_{self.env.task}"
        if self.counterfactual:
            self.env.erased = self.env.background = self.env.target_mask = True
            self.env.__post_init__()  # refresh features with the streams


def dataset_features(env_cfg: TagClutterEnvConfig, stream_storage: str = "image") -> dict:
    """LeRobot dataset features for the env: cameras as video, erased/background streams as
    ``stream_storage`` ("image" or "video"), masks as images."""
    size = env_cfg.image_size
    feats: dict[str, dict] = {
        OBS_STATE: {"dtype": "float32", "shape": (len(STATE_NAMES),), "names": STATE_NAMES},
        ACTION: {"dtype": "float32", "shape": (len(ACTION_NAMES),), "names": ACTION_NAMES},
    }
    for key in env_cfg.pixel_keys:
        parsed = naming.parse_stream_key(key)
        if parsed is None:
            dtype = "video"
        else:
            dtype = "image" if parsed[1] is naming.Stream.TARGET_MASK else stream_storage
        feats[f"{OBS_IMAGES}.{key}"] = {
            "dtype": dtype,
            "shape": (size, size, 3),
            "names": ["height", "width", "channels"],
        }
    return feats


def _open_dataset(cfg: RecordConfig, features: dict) -> LeRobotDataset:
    root = Path(cfg.root) if cfg.root else None
    exists = root is not None and (root / "meta" / "info.json").exists()
    if cfg.resume:
        if not exists:
            raise FileNotFoundError(f"--resume=true but no dataset at {root}; drop --resume to create one.")
        ds = LeRobotDataset.resume(cfg.repo_id, root=root)
        have = {k: f["dtype"] for k, f in ds.meta.features.items() if k.startswith("observation") or k == ACTION}
        want = {k: f["dtype"] for k, f in features.items()}
        if have != want:
            raise ValueError(
                f"The dataset at {root} has features {sorted(have.items())}, this run would write "
                f"{sorted(want.items())}; resume with the same --env options and --stream_storage, or "
                "record to a new --root."
            )
        return ds
    if root is not None and root.exists():
        if not cfg.overwrite:
            raise FileExistsError(
                f"{root} exists; pass --resume=true to append or --overwrite=true to replace it."
            )
        shutil.rmtree(root)
    return LeRobotDataset.create(
        repo_id=cfg.repo_id,
        fps=cfg.env.fps,
        features=features,
        root=root,
        robot_type="fetch",
        use_videos=True,
    )


def record(cfg: RecordConfig) -> LeRobotDataset:
    """Record ``cfg.num_episodes`` successful expert episodes (fewer only if attempts run out)."""
    import gymnasium as gym

    from .expert import run_expert_episode

    features = dataset_features(cfg.env, cfg.stream_storage)
    ds = _open_dataset(cfg, features)
    done = ds.meta.total_episodes
    # Resume from the next unused seed, recorded in the dataset so failures stay skipped.
    attempt = _next_seed_offset(ds) if cfg.resume else 0
    env = gym.make(cfg.env.gym_id, disable_env_checker=True, **cfg.env.gym_kwargs).unwrapped
    image_keys = [k for k in features if k.startswith(OBS_IMAGES)]
    max_attempts = int(cfg.num_episodes * cfg.max_attempts_factor) + 1
    failures = 0
    try:
        with tqdm(total=cfg.num_episodes, initial=done, desc=f"recording {cfg.env.task}", unit="ep") as bar:
            while done < cfg.num_episodes and attempt < max_attempts:
                seed = cfg.seed + attempt
                attempt += 1
                frames: list[dict] = []

                def keep(obs, clean, _info, _last, frames=frames):
                    frame = {OBS_STATE: obs["agent_pos"], ACTION: clean, "task": env.task_description}
                    for k in image_keys:
                        frame[k] = obs["pixels"][k.removeprefix(f"{OBS_IMAGES}.")]
                    frames.append(frame)

                result = run_expert_episode(env, seed=seed, noise_std=cfg.noise_std, on_step=keep)
                if not result["is_success"] and not cfg.keep_failures:
                    failures += 1
                    bar.set_postfix(failures=failures)
                    continue
                for frame in frames:
                    ds.add_frame(frame)
                ds.save_episode(parallel_encoding=False)
                _save_seed_offset(ds, attempt)
                done += 1
                bar.update()
    finally:
        env.close()
        ds.finalize()
    if done < cfg.num_episodes:
        logger.warning(
            "Recorded %d of %d episodes: the expert failed %d times within %d seeds.",
            done,
            cfg.num_episodes,
            failures,
            max_attempts,
        )
    if cfg.push_to_hub:
        ds.push_to_hub(private=cfg.private)
    return ds


SEED_FILE = "tag_record_next_seed.txt"


def _save_seed_offset(ds: LeRobotDataset, offset: int) -> None:
    (Path(ds.root) / "meta" / SEED_FILE).write_text(str(offset))


def _next_seed_offset(ds: LeRobotDataset) -> int:
    path = Path(ds.root) / "meta" / SEED_FILE
    return int(path.read_text()) if path.exists() else ds.meta.total_episodes


# No ``from __future__ import annotations`` here: parser.wrap reads the real annotation.
@parser.wrap()
def record_cli(cfg: RecordConfig) -> None:
    ds = record(cfg)
    print(f"dataset at {ds.root}: {ds.meta.total_episodes} episodes, {ds.meta.total_frames} frames")


def main() -> None:
    os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1 prints a banner per video at its default level
    logging.basicConfig(level=logging.INFO)
    record_cli()


if __name__ == "__main__":
    main()
