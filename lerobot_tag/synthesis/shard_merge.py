"""The shards of an executor run (``--executor.type=local|slurm``) and their merge into ``--output.root``.

Layout, inside the run's work dir (default ``<output.root>.work``)::

    config.json                  the run's settings; a rerun must match them
    shards/shard-00000/          shard 0's dataset; its synthesis_report.json marks it finished
    shards/shard-00000.work/     its staging dir (``runner.WorkDir``: one report per finished episode)
    datatrove/shards/            datatrove's logging dir of the shard tasks (completions/, logs/, stats/)
    datatrove/merge/             the same for the merge task

Each shard is an ordinary one-shard run of ``runner.run``, so it resumes per episode after a kill. The merge
is LeRobot's ``aggregate_datasets`` in shard order: shards are contiguous blocks of the source episodes,
so the output has the episodes and frames of an unsharded run, in the same order. ``aggregate_datasets``
shifts each shard's ``episode_index`` and ``index`` by the episodes and frames of the shards before it,
but it does not know the counterfactual frame store (``counterfactual/`` in each shard, keyed by the
shard's own indices), so the store's files are rewritten here with the same shifts and checked against
the merged episode table. Like a one-shard run, the merge is written to a hidden sibling of
``output.root`` and renamed into place only when complete.
"""

from __future__ import annotations

import copy
import json
import logging
import shutil
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
from tqdm import tqdm

from lerobot.datasets.aggregate import aggregate_datasets
from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata

from lerobot_tag.datasets import frame_store

from . import runner
from .config import SynthesizeConfig
from .report import merge_run_reports

SHARDS_DIR = "shards"
log = logging.getLogger(__name__)


def shard_root(cfg: SynthesizeConfig, rank: int) -> Path:
    return cfg.work_dir / SHARDS_DIR / f"shard-{rank:05d}"


def shard_config(cfg: SynthesizeConfig, rank: int) -> SynthesizeConfig:
    """The one-shard run of task ``rank``: the run's settings with its own output, work dir and repo id.

    Copied rather than constructed: ``cfg`` was validated as a whole, and the rule that stops a shard run
    by hand from writing a frame store (nothing could merge it) does not apply under an executor, whose
    merge renumbers the store.
    """
    c = copy.deepcopy(cfg)
    c.executor, c.shard_index = None, rank
    c.output.root = str(shard_root(cfg, rank))
    c.output.work_dir = None  # "<shard root>.work"
    c.output.repo_id = f"{cfg.output_repo_id}_shard-{rank:05d}"
    c.output.push_to_hub = False
    return c


def _total(root: Path, key: str) -> int:
    return int(json.loads((root / "meta" / "info.json").read_text())[key])


def merge_shards(cfg: SynthesizeConfig) -> dict:
    """Merge the finished shards into ``output.root``; returns the run report. Rerunning after a kill
    rebuilds the merge from the shards; rerunning a finished merge does nothing."""
    out_root = Path(cfg.output.root)
    fingerprint = cfg.fingerprint()
    if (done := runner.finished_or_free(out_root, fingerprint)) is not None:
        return done
    shards = [shard_config(cfg, rank) for rank in range(cfg.num_shards)]
    reports = []
    for c in shards:
        report = runner.finished_report(Path(c.output.root), c.fingerprint())
        if report is None:
            raise RuntimeError(
                f"shard {c.shard_index} ({c.output.root}) is not finished, so nothing is merged yet. Rerun the "
                "same command: finished shards are skipped and unfinished ones resume."
            )
        reports.append(report)

    partial = runner.partial_path(out_root)
    if partial.exists():
        shutil.rmtree(partial)  # left by a merge that was killed; rebuilt from the shards
    out_root.parent.mkdir(parents=True, exist_ok=True)
    roots = [Path(c.output.root) for c in shards if _total(Path(c.output.root), "total_episodes") > 0]
    if roots:  # aggregate_datasets cannot read a shard without episodes; it adds nothing anyway
        repo_ids = [c.output_repo_id for c in shards if Path(c.output.root) in roots]
        aggregate_datasets(repo_ids, cfg.output_repo_id, roots=roots, aggr_root=partial)
        if cfg.output.stream_storage == "sidecar":
            renumber_frame_stores(roots, partial, cfg.output_repo_id)
    else:  # every episode of every shard was dropped: the output is an empty dataset like any shard's
        shutil.copytree(shards[0].output.root, partial, ignore=shutil.ignore_patterns(runner.REPORT_NAME))

    merged = merge_run_reports(reports)
    stage_fps = [r["stage_fps"] for r in reports if r["stage_fps"]]
    run_report = {
        "config": fingerprint,
        "source": reports[0]["source"],
        "cameras": reports[0]["cameras"],
        "streams": reports[0]["streams"],
        "executor": cfg.executor.type if cfg.executor is not None else None,
        "shards": merged["shards"],
        "summary": merged["summary"],
        # each shard's own throughput, and their mean (the shards may have run at the same time)
        "shard_stage_fps": [r["stage_fps"] for r in reports],
        "stage_fps": {
            k: sum(f[k] for f in stage_fps if k in f) / sum(k in f for f in stage_fps)
            for k in sorted({k for f in stage_fps for k in f})
        },
        "synthesis_seconds": round(sum(r["synthesis_seconds"] for r in reports), 3),
        "episodes": merged["episodes"],
    }
    return runner.finish(cfg, out_root, run_report)


def renumber_frame_stores(roots: list[Path], dst: Path, repo_id: str) -> None:
    """Copy each shard's frame store into ``dst`` with the merge's shifts of ``episode_index`` and ``index``.

    The PNG bytes and states are copied as they are; only the ``index`` column and the file's episode
    number change. Every file is checked against ``dst``'s episode table, which ``aggregate_datasets``
    wrote, so a merge that numbered the frames otherwise fails here instead of at training time.
    """
    shapes = None
    for root in roots:
        have = json.loads((frame_store.store_dir(root) / frame_store.INFO_FILE).read_text())["streams"]
        have = {k: v["shape"] for k, v in have.items()}
        if shapes is not None and have != shapes:
            raise ValueError(f"the frame stores of the shards differ ({shapes} vs {have} in {root}).")
        shapes = have
    frame_store.FrameStoreWriter(dst, shapes)  # writes the store's info.json

    merged = LeRobotDatasetMetadata(repo_id, root=dst).episodes
    first_index = [int(i) for i in merged["dataset_from_index"]]
    length = [int(n) for n in merged["length"]]
    jobs, episode_offset, frame_offset = [], 0, 0
    for root in roots:
        episodes = _total(root, "total_episodes")
        jobs += [(root, key, ep, episode_offset, frame_offset) for key in shapes for ep in range(episodes)]
        episode_offset += episodes
        frame_offset += _total(root, "total_frames")
    if episode_offset != len(first_index):
        raise RuntimeError(f"the merged dataset has {len(first_index)} episodes, the shards {episode_offset}.")

    for root, key, ep, episode_offset, frame_offset in tqdm(jobs, desc="renumbering the frame store", unit="file"):
        src = frame_store.episode_path(root, key, ep)
        if not src.is_file():
            raise FileNotFoundError(f"shard {root} has no {key} frames for its episode {ep} ({src}).")
        table = pa.ipc.open_file(pa.memory_map(str(src))).read_all()
        new_ep = ep + episode_offset
        index = pc.add(table.column("index"), pa.scalar(frame_offset, pa.int64()))
        if table.num_rows != length[new_ep] or index[0].as_py() != first_index[new_ep]:
            raise RuntimeError(
                f"{src} holds frames {index[0].as_py()}.. ({table.num_rows}) after the shift, but the merged "
                f"episode {new_ep} starts at {first_index[new_ep]} ({length[new_ep]} frames)."
            )
        table = table.set_column(table.schema.get_field_index("index"), "index", index)
        frame_store.write_table(frame_store.episode_path(dst, key, new_ep), table)
