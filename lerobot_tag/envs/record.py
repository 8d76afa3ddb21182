"""``lerobot-tag-record``: scripted-expert demonstrations as a LeRobotDataset v3.

    lerobot-tag-record --env.task=reach --num_episodes=100 --root=data/tag_reach

Writes through LeRobot's own API (``LeRobotDataset.create`` / ``add_frame`` / ``save_episode`` /
``finalize``): cameras as videos, the instruction as the frame's task, stats computed by LeRobot. The
``_erased`` / ``_background`` / ``_target_mask`` streams go to the dataset's counterfactual frame store
by default (read only for swapped samples), or with ``--stream_storage=image|video`` into LeRobot
features. Episode ``i`` uses seed
``seed + i``, so ``--resume=true`` continues an interrupted run with the same episodes it would
have recorded. The recorded action is the expert's clean action; the executed one carries DART
noise. Failed expert episodes are dropped (and their seeds skipped) unless ``--keep_failures``.

The command shows one progress bar; what LeRobot, PyAV / ffmpeg and Python print while it records goes
to ``--log_path`` (default ``<root>.record.log``), whose path it prints first.
"""

import logging
import os
import shutil
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from tqdm import tqdm

from lerobot.configs import parser
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import ACTION, HF_LEROBOT_HOME, OBS_IMAGES, OBS_STATE

from .. import naming
from ..cli_help import doc_summary, print_help_if_asked
from ..datasets.frame_store import FrameStoreWriter
from ..datasets.layout import check_stream_storage, pixel_layout
from .configs import TagClutterEnvConfig

logger = logging.getLogger(__name__)
STATE_NAMES = ["x", "y", "z", "gripper_opening"]
ACTION_NAMES = ["dx", "dy", "dz", "grip"]
USAGE = "%(prog)s [--env.task=reach] [--num_episodes=50] [--root=DIR] [--repo_id=ID] [--option=value ...]"


@dataclass
class RecordConfig:
    env: TagClutterEnvConfig = field(default_factory=TagClutterEnvConfig)
    root: str | None = None  # local folder of the dataset; None: $HF_LEROBOT_HOME/<repo_id>
    repo_id: str | None = None  # the dataset's repo id; None: local/tag_clutter_<--env.task>
    num_episodes: int = 50  # successful expert episodes to record (fewer only if --max_attempts_factor runs out)
    seed: int = 0  # attempt n (from 0) is reset with seed + n; a failed attempt's seed is not reused
    noise_std: float = 0.3  # DART noise on the executed xyz action (action units); the clean action is recorded
    # Which counterfactual streams (erased, background, target mask) of --env.stream_cameras to record.
    # Unset: all three, unless some --env.erased / --env.background / --env.target_mask is true, then
    # exactly those. true: all three. false: what those flags say (all off: cameras only).
    counterfactual: bool | None = None
    # How the counterfactual streams are stored. "sidecar": PNG frames in the dataset's
    # counterfactual frame store (lerobot_tag.datasets.frame_store), which the swap step reads
    # only for the samples it swaps. "image" / "video": LeRobot features (PNG / AV1 like the cameras),
    # which LeRobot's reader decodes for every sample, swapped or not (image: once per row of the
    # action chunk). Target masks are PNG in every case (exact).
    stream_storage: str = "sidecar"
    keep_failures: bool = False  # also record the episodes the expert failed (dropped by default)
    max_attempts_factor: float = 1.5  # give up after num_episodes * factor seeds
    resume: bool = False  # append to the dataset at --root, continuing with the seeds it has not tried yet
    overwrite: bool = False  # delete the dataset at --root first (without it, an existing --root is refused)
    push_to_hub: bool = False  # push the finished dataset to the hub under --repo_id
    private: bool = False  # with --push_to_hub: a private hub repository
    # The command's log: what LeRobot, PyAV / ffmpeg and Python print while it records (appended, one header line
    # per run); the terminal shows only the progress bar. None: <root>.record.log, beside the dataset's folder.
    log_path: str | None = None

    def __post_init__(self):
        if self.num_episodes < 1:
            raise ValueError(f"num_episodes={self.num_episodes} must be at least 1.")
        if self.noise_std < 0:
            raise ValueError(f"noise_std={self.noise_std} must be >= 0 (0 records the noiseless expert).")
        check_stream_storage(self.stream_storage)
        if self.resume and self.overwrite:
            raise ValueError("--resume and --overwrite exclude each other; pick one.")
        if self.repo_id is None:
            self.repo_id = f"local/tag_clutter_{self.env.task}"
        if self.counterfactual is None:
            self.counterfactual = not (self.env.erased or self.env.background or self.env.target_mask)
        if self.counterfactual:
            self.env.erased = self.env.background = self.env.target_mask = True
            self.env.__post_init__()  # refresh features with the streams


def dataset_layout(env_cfg: TagClutterEnvConfig, stream_storage: str = "sidecar") -> tuple[dict, dict]:
    """Where each of the env's pixel streams goes: (LeRobot features, frame-store streams).

    Cameras are video features. The counterfactual streams are ``stream_storage`` ("image" or
    "video") features, target masks image features; with "sidecar" they all go to the frame store
    instead (full key -> (H, W, 3)), and none is a feature."""
    size = env_cfg.image_size
    feats: dict[str, dict] = {
        OBS_STATE: {"dtype": "float32", "shape": (len(STATE_NAMES),), "names": STATE_NAMES},
        ACTION: {"dtype": "float32", "shape": (len(ACTION_NAMES),), "names": ACTION_NAMES},
    }
    pixels, stored = pixel_layout(env_cfg.pixel_keys, (size, size, 3), stream_storage)
    return feats | pixels, stored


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
            raise FileExistsError(f"{root} exists; pass --resume=true to append or --overwrite=true to replace it.")
        shutil.rmtree(root)
    return LeRobotDataset.create(
        repo_id=cfg.repo_id,
        fps=cfg.env.fps,
        features=features,
        root=root,
        robot_type="fetch",
        use_videos=True,
    )


def record(cfg: RecordConfig, progress: TextIO | None = None) -> LeRobotDataset:
    """Record ``cfg.num_episodes`` successful expert episodes (fewer only if attempts run out), then push them
    with ``--push_to_hub``. ``progress``: the stream of the episodes' progress bar (None: stderr)."""
    ds = _record(cfg, progress)
    if cfg.push_to_hub:
        ds.push_to_hub(private=cfg.private)
    return ds


def _record(cfg: RecordConfig, progress: TextIO | None) -> LeRobotDataset:
    import gymnasium as gym

    from .expert import run_expert_episode

    features, stored = dataset_layout(cfg.env, cfg.stream_storage)
    ds = _open_dataset(cfg, features)
    writer = FrameStoreWriter(ds.root, stored) if stored else None
    done = ds.meta.total_episodes
    # Resume from the next unused seed, recorded in the dataset so failures stay skipped.
    attempt = _next_seed_offset(ds) if cfg.resume else 0
    env = gym.make(cfg.env.gym_id, disable_env_checker=True, **cfg.env.gym_kwargs).unwrapped
    image_keys = [k for k in features if k.startswith(OBS_IMAGES)]
    max_attempts = int(cfg.num_episodes * cfg.max_attempts_factor) + 1
    failures = 0
    try:
        with tqdm(
            total=cfg.num_episodes, initial=done, desc=f"recording {cfg.env.task}", unit="ep", file=progress
        ) as bar:
            while done < cfg.num_episodes and attempt < max_attempts:
                seed = cfg.seed + attempt
                attempt += 1
                frames: list[dict] = []

                def keep(obs, clean, _info, _last, frames=frames):
                    frame = {OBS_STATE: obs["agent_pos"], ACTION: clean, "task": env.task_description}
                    for k in [*image_keys, *stored]:
                        frame[k] = obs["pixels"][k.removeprefix(f"{OBS_IMAGES}.")]
                    frames.append(frame)

                result = run_expert_episode(env, seed=seed, noise_std=cfg.noise_std, on_step=keep)
                if not result["is_success"] and not cfg.keep_failures:
                    failures += 1
                    bar.set_postfix(failures=failures)
                    continue
                if writer is not None:  # before save_episode: a cut-off episode is recorded again
                    writer.write_episode(
                        ds.meta.total_episodes,
                        ds.meta.total_frames,
                        {k: [f.pop(k) for f in frames] for k in stored},
                        states=[f[OBS_STATE] for f in frames],
                    )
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
    return ds


SEED_FILE = "tag_record_next_seed.txt"


def _save_seed_offset(ds: LeRobotDataset, offset: int) -> None:
    (Path(ds.root) / "meta" / SEED_FILE).write_text(str(offset))


def _next_seed_offset(ds: LeRobotDataset) -> int:
    path = Path(ds.root) / "meta" / SEED_FILE
    return int(path.read_text()) if path.exists() else ds.meta.total_episodes


def log_path(cfg: RecordConfig) -> Path:
    """``--log_path``, or ``<root>.record.log`` beside the dataset's folder (LeRobot's default root without
    ``--root``)."""
    if cfg.log_path:
        return Path(cfg.log_path)
    root = Path(cfg.root) if cfg.root else HF_LEROBOT_HOME / cfg.repo_id
    root = root if root.name else root.resolve()  # --root=. names no folder
    return root.with_name(f"{root.name}.record.log")


@contextmanager
def quiet_output(log: Path) -> Iterator[TextIO]:
    """While recording, append everything written to stdout and stderr to ``log``, by Python (logging, warnings)
    and by C libraries alike (ffmpeg prints through libav's own callback, which LeRobot restores after each
    video), and yield the terminal's stderr for the one progress bar.

    Two sources of per-episode noise are turned off at the source for the run, and restored afterwards:
    ``datasets``' Map progress bar (LeRobot's ``embed_images`` maps every saved episode) and libav's info
    messages (the mp4 muxer's "moving the moov atom" line for each camera's video as episodes are appended);
    libav's warnings and errors still reach the log."""
    import av
    from datasets.utils import are_progress_bars_disabled, disable_progress_bars, enable_progress_bars

    log.parent.mkdir(parents=True, exist_ok=True)
    bars_were_disabled = are_progress_bars_disabled()
    disable_progress_bars()
    av.logging.set_libav_level(av.logging.WARNING)
    sys.stdout.flush()
    sys.stderr.flush()
    saved = {fd: os.dup(fd) for fd in (1, 2)}
    terminal = os.fdopen(os.dup(saved[2]), "w", buffering=1)
    try:
        with open(log, "a", buffering=1) as out:
            out.write(f"== {time.strftime('%Y-%m-%d %H:%M:%S')} lerobot-tag-record {' '.join(sys.argv[1:])}\n")
            out.flush()
            for fd in saved:
                os.dup2(out.fileno(), fd)
            try:
                yield terminal
            finally:
                sys.stdout.flush()
                sys.stderr.flush()
                for fd, copy in saved.items():
                    os.dup2(copy, fd)
    finally:
        for copy in saved.values():
            os.close(copy)
        terminal.close()
        av.logging.set_libav_level(av.logging.INFO)  # libav's own default
        if not bars_were_disabled:
            enable_progress_bars()


# No ``from __future__ import annotations`` here: parser.wrap reads the real annotation.
@parser.wrap()
def record_cli(cfg: RecordConfig) -> None:
    log = log_path(cfg)
    print(f"lerobot-tag-record: messages (LeRobot, PyAV / ffmpeg, Python) go to {log}", file=sys.stderr, flush=True)
    try:
        with quiet_output(log) as terminal:
            ds = _record(cfg, progress=terminal)
    except BaseException:
        print(f"lerobot-tag-record failed; the messages before the error are in {log}", file=sys.stderr)
        raise
    if cfg.push_to_hub:
        ds.push_to_hub(private=cfg.private)
    print(summary(cfg, ds))


def summary(cfg: RecordConfig, ds: LeRobotDataset) -> str:
    """What was written and where, with the dataset flags that train on it (LeRobot looks a dataset up
    on the hub unless it is given its root)."""
    streams = sorted(k for k in cfg.env.pixel_keys if naming.parse_stream_key(k) is not None)
    where = "the frame store" if cfg.stream_storage == "sidecar" else f"{cfg.stream_storage} features"
    episodes = f"{ds.meta.total_episodes} episodes"
    if ds.meta.total_episodes < cfg.num_episodes:
        episodes += f" of the {cfg.num_episodes} asked for (the expert failed too often; see --max_attempts_factor)"
    return (
        f"dataset {cfg.repo_id} at {ds.root}: {episodes}, {ds.meta.total_frames} frames; counterfactual streams "
        f"({where}): {', '.join(streams) or 'none'}\n"
        f"train on it with: lerobot-train --dataset.repo_id={cfg.repo_id} --dataset.root={ds.root} ..."
    )


def main() -> None:
    if print_help_if_asked(
        RecordConfig, "lerobot-tag-record", sys.argv[1:], USAGE, doc_summary(__doc__), "Full guide: docs/envs.md."
    ):
        return
    os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1 prints a banner per video at its default level
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    record_cli()


if __name__ == "__main__":
    main()
