"""Runs the pipeline over a dataset shard: resumable staging, then one atomic assembly step.

Layout of the work directory (default ``<output.root>.work``)::

    config.json                 the run's fingerprint; a resumed run must match it
    instruction_cache.json      the JSON instruction cache
    episodes/ep_000012.npz      synthesized streams of a kept episode
    episodes/ep_000012.json     its report; written last, so it marks the episode as finished

Killing the run loses at most the episode in progress. Once every episode of the shard has a report,
the output dataset is written through ``LeRobotDataset.create/add_frame/save_episode/finalize`` into a
temporary sibling directory that is renamed to ``output.root`` only when complete. The input dataset
is only ever read.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import OBS_STATE

from lerobot_tag import naming
from lerobot_tag.datasets import episode_io, frame_store

from . import masks as mask_ops
from . import source_masks
from .components import NotLoaded
from .config import SynthesizeConfig
from .parse import InstructionCache
from .pipeline import CounterfactualSynthesizer, EpisodeResult, PipelineSettings
from .report import summarize, write_json_atomic

REPORT_NAME = "synthesis_report.json"
log = logging.getLogger(__name__)


def shard_episodes(episodes: list[int], num_shards: int, shard_index: int) -> list[int]:
    """Contiguous blocks, so merging the shards in shard order keeps the source episode order."""
    return [int(e) for e in np.array_split(np.asarray(episodes, dtype=int), num_shards)[shard_index]]


def build_synthesizer(cfg: SynthesizeConfig, cache: InstructionCache) -> CounterfactualSynthesizer:
    """The real components, loaded from ``cfg.models`` (hub ids or local paths); only those the settings
    use: ``--masks=dataset`` tracks nothing unless the background stream is asked for, and without
    verification it needs no VLM either."""
    from .detect import GroundingDinoDetector
    from .inpaint import make_inpainter
    from .loading import resolve_device
    from .parse import VLMTargetParser
    from .track import Sam2VideoTracker
    from .verify import AcceptAllVerifier, VLMVerifier
    from .vlm import QwenVLM

    device = resolve_device(cfg.device)
    tracks = cfg.masks == "detect" or "background" in cfg.stream_list
    vlm = (
        QwenVLM(cfg.models.vlm, device=device, max_new_tokens=cfg.parse.max_new_tokens)
        if tracks or cfg.verify.enabled
        else None
    )
    options = {"radius": cfg.inpaint.radius, "minimax_weights": cfg.inpaint.minimax_weights, "device": device}
    inpainter = make_inpainter(cfg.inpaint.backend, **options)
    erase_inpainter = inpainter if cfg.mode == "erase" else make_inpainter(cfg.mode, **options)
    return CounterfactualSynthesizer(
        parser=VLMTargetParser(vlm, max_objects=cfg.parse.max_objects) if vlm else NotLoaded("target parsing"),
        detector=GroundingDinoDetector(cfg.models.detector, device=device, text_threshold=cfg.detection.text_threshold)
        if tracks
        else NotLoaded("detection"),
        tracker=Sam2VideoTracker(cfg.models.tracker, device=device) if tracks else NotLoaded("tracking"),
        inpainter=erase_inpainter,
        background_inpainter=inpainter,
        verifier=VLMVerifier(vlm, cfg.verify.num_frames) if cfg.verify.enabled else AcceptAllVerifier(),
        settings=settings_from(cfg),
        cache=cache,
    )


def settings_from(cfg: SynthesizeConfig) -> PipelineSettings:
    d = cfg.detection
    return PipelineSettings(
        initial_threshold=d.initial_threshold,
        threshold_step=d.threshold_step,
        max_attempts=cfg.max_attempts,
        max_area_fraction=d.max_area_fraction,
        background_max_area_fraction=d.background_max_area_fraction,
        dilation_kernel=cfg.dilation_kernel,
        prompt_frame=d.prompt_frame,
        prompt_candidates=d.prompt_candidates,
        parse_frames=cfg.parse.num_frames,
        max_boxes=d.max_boxes,
    )


def check_or_write_fingerprint(path: Path, fingerprint: dict) -> None:
    """``path/config.json`` records the settings of the run that owns ``path``; a rerun must match them."""
    f = path / "config.json"
    if f.exists():
        old = json.loads(f.read_text())
        if old != json.loads(json.dumps(fingerprint)):
            diff = sorted(
                k for k in set(old) | set(fingerprint) if old.get(k) != json.loads(json.dumps(fingerprint.get(k)))
            )
            raise ValueError(
                f"{path} holds a run with different settings ({diff}). Rerun with the same "
                "settings to resume it, or choose another --output.root / --output.work_dir."
            )
    else:
        write_json_atomic(f, fingerprint)


class WorkDir:
    """The staging area: one report (and, if kept, one npz) per finished episode."""

    def __init__(self, path: Path):
        self.path = path
        self.episodes = path / "episodes"

    def lock(self) -> None:
        """Exclusive for the life of this process (the OS releases it when the process dies, even on
        SIGKILL), so two runs never write the same work dir and a killed run never blocks a rerun."""
        import fcntl

        self.path.mkdir(parents=True, exist_ok=True)
        self._lock_file = open(self.path / "lock", "w")  # noqa: SIM115  (held until exit)
        try:
            fcntl.flock(self._lock_file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as e:
            self._lock_file.close()
            raise RuntimeError(
                f"another lerobot-tag-synthesize run is using {self.path}; wait for it, or give this run its "
                "own --output.root (each shard needs its own)."
            ) from e

    def unlock(self) -> None:
        if getattr(self, "_lock_file", None) is not None:
            self._lock_file.close()
            self._lock_file = None

    def check_or_write_fingerprint(self, fingerprint: dict) -> None:
        self.episodes.mkdir(parents=True, exist_ok=True)
        for stale in self.episodes.glob(".*"):  # temporary files of writes a kill interrupted
            stale.unlink(missing_ok=True)
        check_or_write_fingerprint(self.path, fingerprint)

    def report_path(self, ep: int) -> Path:
        return self.episodes / f"ep_{ep:06d}.json"

    def arrays_path(self, ep: int) -> Path:
        return self.episodes / f"ep_{ep:06d}.npz"

    def is_done(self, ep: int) -> bool:
        rp = self.report_path(ep)
        if not rp.exists():
            return False
        report = json.loads(rp.read_text())
        return not report["kept"] or self.arrays_path(ep).exists()

    def save(self, result: EpisodeResult) -> None:
        ep = result.report.episode_index
        if result.report.kept:
            arrays = {}
            for cam, frames in result.erased.items():
                arrays[f"erased/{cam}"] = frames
                arrays[f"mask/{cam}"] = np.packbits(result.masks[cam], axis=-1)
                arrays[f"mask_shape/{cam}"] = np.asarray(result.masks[cam].shape)
            for cam, image in result.background.items():
                arrays[f"background/{cam}"] = image
            fd, tmp = tempfile.mkstemp(prefix=".ep.", suffix=".npz", dir=self.episodes)
            os.close(fd)
            try:
                np.savez_compressed(tmp, **arrays)
                os.replace(tmp, self.arrays_path(ep))
            except BaseException:
                Path(tmp).unlink(missing_ok=True)
                raise
        write_json_atomic(self.report_path(ep), result.report.to_dict())

    def load_arrays(self, ep: int) -> dict[str, dict[str, np.ndarray]]:
        out: dict[str, dict[str, np.ndarray]] = {"erased": {}, "mask": {}, "background": {}}
        with np.load(self.arrays_path(ep)) as z:
            for key in z.files:
                kind, cam = key.split("/", 1)
                if kind == "mask":
                    shape = tuple(z[f"mask_shape/{cam}"])
                    out["mask"][cam] = np.unpackbits(z[key], axis=-1, count=shape[-1]).astype(bool)
                elif kind in out:
                    out[kind][cam] = z[key]
        return out

    def reports(self, episodes: list[int]) -> list[dict]:
        return [json.loads(self.report_path(e).read_text()) for e in episodes]


def finished_report(out_root: Path, fingerprint: dict) -> dict | None:
    """The report of a finished run of these settings at ``out_root``, else None."""
    done = Path(out_root) / REPORT_NAME
    if done.exists() and (report := json.loads(done.read_text())).get("config") == json.loads(json.dumps(fingerprint)):
        return report
    return None


def finished_or_free(out_root: Path, fingerprint: dict) -> dict | None:
    """The report when ``out_root`` holds a finished run of these settings (a rerun does nothing), None
    when it does not exist yet; any other folder there is refused rather than overwritten."""
    if not out_root.exists():
        return None
    if (done := finished_report(out_root, fingerprint)) is not None:
        log.info("%s is already complete; nothing to do.", out_root)
        return done
    raise FileExistsError(
        f"--output.root={out_root} already exists and is not a finished run of these settings. "
        "Choose a new directory or delete it."
    )


def partial_path(out_root: Path) -> Path:
    """Where the output is written before it is renamed to ``out_root``, complete."""
    return out_root.parent / f".{out_root.name}.partial"


def run(cfg: SynthesizeConfig, synthesizer: CounterfactualSynthesizer | None = None) -> dict:
    """Synthesize the shard and assemble the output; returns the run report. Safe to rerun after a kill."""
    out_root = Path(cfg.output.root)
    work = WorkDir(cfg.work_dir)
    fingerprint = cfg.fingerprint()
    if (done := finished_or_free(out_root, fingerprint)) is not None:
        return done
    work.lock()
    try:
        return _run_locked(cfg, work, fingerprint, out_root, synthesizer)
    finally:
        work.unlock()


def _run_locked(cfg, work, fingerprint, out_root, synthesizer):
    if out_root.exists():  # another run finished it while this one waited to start
        raise FileExistsError(f"--output.root={out_root} was written by another run meanwhile.")
    work.check_or_write_fingerprint(fingerprint)

    source = episode_io.open_source(cfg.dataset.repo_id, cfg.dataset.root)
    cameras = episode_io.resolve_cameras(cfg.camera_list, source)
    streams = tuple(cfg.stream_list)
    requested = cfg.dataset.episodes if cfg.dataset.episodes is not None else list(range(source.meta.total_episodes))
    bad = [e for e in requested if not 0 <= e < source.meta.total_episodes]
    if bad:
        raise ValueError(f"--dataset.episodes {bad} out of range: the dataset has {source.meta.total_episodes}.")
    episodes = shard_episodes(requested, cfg.num_shards, cfg.shard_index)
    mask_where = source_masks.locate(source, cameras) if cfg.masks == "dataset" else {}
    pending = [e for e in episodes if not work.is_done(e)]
    log.info(
        "shard %d/%d: %d episodes, %d already finished",
        cfg.shard_index,
        cfg.num_shards,
        len(episodes),
        len(episodes) - len(pending),
    )

    cache = InstructionCache(cfg.parse.cache_path or work.path / "instruction_cache.json")
    t0 = time.perf_counter()
    if pending and synthesizer is None:
        synthesizer = build_synthesizer(cfg, cache)
    elif synthesizer is not None:
        synthesizer.cache = cache
    shard = f"shard {cfg.shard_index}/{cfg.num_shards}: " if cfg.num_shards > 1 else ""
    for ep in tqdm(pending, desc=f"{shard}synthesizing episodes", unit="ep"):
        items = episode_io.read_episode(source, ep)
        frames = {cam: episode_io.camera_frames(items, cam) for cam in cameras}
        given = {}
        if mask_where:
            given["target_masks"] = {cam: source_masks.read(source, ep, items, cam, mask_where[cam]) for cam in cameras}
        result = synthesizer.run_episode(ep, items[0]["task"], frames, streams, **given)
        work.save(result)
    synth_seconds = time.perf_counter() - t0

    reports = work.reports(episodes)
    assemble(cfg, source, cameras, streams, work, reports)
    run_report = {
        "config": fingerprint,
        "source": {"repo_id": cfg.dataset.repo_id, "root": cfg.dataset.root},
        "cameras": cameras,
        "streams": list(streams),
        "shard": {"index": cfg.shard_index, "num_shards": cfg.num_shards, "episodes": episodes},
        "summary": summarize(reports),
        "stage_fps": synthesizer.stage_fps() if synthesizer is not None else {},
        "synthesis_seconds": round(synth_seconds, 3),
        "episodes": reports,
    }
    return finish(cfg, out_root, run_report)


def assemble(
    cfg: SynthesizeConfig,
    source: LeRobotDataset,
    cameras: list[str],
    streams: tuple[str, ...],
    work: WorkDir,
    reports: list[dict],
) -> None:
    """Write the output dataset into a temporary sibling of ``output.root`` (renamed in ``finish``)."""
    out_root = Path(cfg.output.root)
    partial = partial_path(out_root)
    if partial.exists():
        shutil.rmtree(partial)  # left by a run killed during assembly; rebuilt from the staged episodes
    out_root.parent.mkdir(parents=True, exist_ok=True)
    features = episode_io.output_features(source, cameras, list(streams))
    if cfg.output.copy_source:
        return assemble_beside_copy(source, cameras, streams, work, reports, partial, features)
    stored = {}
    if cfg.output.stream_storage == "sidecar":  # the streams go to the frame store, not to features
        stored = {k: frame_store.hwc_shape(features.pop(k)) for k in list(features) if naming.is_counterfactual_key(k)}
    dst = LeRobotDataset.create(
        repo_id=cfg.output_repo_id,
        fps=source.meta.fps,
        features=features,
        root=partial,
        robot_type=source.meta.robot_type,
        use_videos=len(source.meta.video_keys) > 0,
    )
    writer = frame_store.FrameStoreWriter(partial, stored) if stored else None
    out_idx = 0
    for report in tqdm([r for r in reports if r["kept"]], desc="writing dataset", unit="ep"):
        ep = report["episode_index"]
        arrays = work.load_arrays(ep)
        frames = []
        for t, item in enumerate(episode_io.read_episode(source, ep)):
            frame = episode_io.frame_for_output(item, source)
            for cam in cameras:
                if "erased" in streams:
                    frame[naming.erased_key(cam)] = arrays["erased"][cam][t]
                    frame[naming.target_mask_key(cam)] = mask_ops.to_mask_image(arrays["mask"][cam][t])
                if "background" in streams:
                    frame[naming.background_key(cam)] = arrays["background"][cam]
            frames.append(frame)
        if writer is not None:
            states = [f[OBS_STATE] for f in frames] if OBS_STATE in features else None
            writer.write_episode(
                out_idx, dst.meta.total_frames, {k: [f.pop(k) for f in frames] for k in stored}, states=states
            )
        for frame in frames:
            dst.add_frame(frame)
        dst.save_episode()
        report["output_episode_index"] = out_idx
        out_idx += 1
    dst.finalize()
    if out_idx == 0:
        log.warning("every episode was dropped; the output dataset has no episodes (see the report).")


def assemble_beside_copy(
    source: LeRobotDataset,
    cameras: list[str],
    streams: tuple[str, ...],
    work: WorkDir,
    reports: list[dict],
    partial: Path,
    features: dict,
) -> None:
    """``--output.copy_source``: the source's files copied unchanged (not its frame store, whose streams this run
    replaces), the synthesized streams in a new frame store under the source's own episode and frame indices."""
    dropped = [r["episode_index"] for r in reports if not r["kept"]]
    if dropped:
        raise ValueError(
            f"--output.copy_source=true keeps every source episode, but {len(dropped)} were dropped (first: "
            f"{dropped[:5]}); rerun with --output.copy_source=false (the output then holds the kept episodes only) "
            "or with --verify.enabled=false."
        )
    top = Path(source.root)
    shutil.copytree(top, partial, ignore=lambda d, _: [frame_store.STORE_DIR] if Path(d) == top else [])
    stored = {k: frame_store.hwc_shape(f) for k, f in features.items() if naming.is_counterfactual_key(k)}
    writer = frame_store.FrameStoreWriter(partial, stored)
    states = source.hf_dataset.with_format(None)[OBS_STATE] if OBS_STATE in source.meta.features else None
    for report in tqdm(reports, desc="writing frame store", unit="ep"):
        ep = report["episode_index"]
        arrays = work.load_arrays(ep)
        rows = episode_io.episode_range(source, ep)
        frames: dict[str, list[np.ndarray]] = {}
        for cam in cameras:
            if "erased" in streams:
                frames[naming.erased_key(cam)] = list(arrays["erased"][cam])
                frames[naming.target_mask_key(cam)] = [mask_ops.to_mask_image(m) for m in arrays["mask"][cam]]
            if "background" in streams:
                frames[naming.background_key(cam)] = [arrays["background"][cam]] * len(rows)
        ep_states = [np.asarray(states[i], dtype=np.float32) for i in rows] if states is not None else None
        writer.write_episode(ep, rows.start, frames, states=ep_states)
        report["output_episode_index"] = ep


def finish(cfg: SynthesizeConfig, out_root: Path, run_report: dict) -> dict:
    """Complete the output written to ``partial_path(out_root)``: report in, renamed, pushed if asked."""
    partial = partial_path(out_root)
    write_json_atomic(partial / REPORT_NAME, run_report)
    os.replace(partial, out_root)
    write_json_atomic(cfg.work_dir / REPORT_NAME, run_report)
    if cfg.output.push_to_hub:
        LeRobotDataset(cfg.output_repo_id, root=out_root).push_to_hub(private=cfg.output.private)
    return run_report
