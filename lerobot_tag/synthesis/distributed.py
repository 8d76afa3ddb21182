"""``lerobot-tag-synthesize --executor.type=local|slurm``: the shards as a datatrove pipeline.

LeRobot ports large datasets this way (``examples/port_datasets``): one datatrove task per shard, a
``LocalPipelineExecutor`` on one machine or a ``SlurmPipelineExecutor`` on a cluster, then one task that
merges the shards with ``lerobot.datasets.aggregate``. Here task ``rank`` runs ``runner.run`` for
``--shard_index=rank`` of ``--num_shards`` (the world size) into its own shard dataset
(``shard_merge.shard_root``), and the merge task writes ``--output.root``.

Two kinds of resume stack up. datatrove skips every task that wrote its completion marker
(``<logs_dir>/shards/completions/<rank>``); a task that was killed runs again, and its shard run keeps
every episode it had finished (``runner.WorkDir``), so a kill loses at most one episode per running task.
The merge runs only after every shard task succeeded: locally after the shard tasks return, on Slurm as a
job with ``--dependency=afterok`` on the shard array; it checks each shard's report itself as well.
"""

from __future__ import annotations

import copy
import json
import logging
import math
import os
import shutil
import sys
from contextlib import contextmanager
from pathlib import Path

import dill
from datatrove.executor import LocalPipelineExecutor
from datatrove.executor.slurm import SlurmPipelineExecutor
from datatrove.pipeline.base import PipelineStep

from . import runner, source_masks
from .config import LocalExecutorConfig, SlurmExecutorConfig, SynthesizeConfig
from .shard_merge import merge_shards, shard_config

log = logging.getLogger(__name__)


class _ToLoguru(logging.Handler):
    """datatrove writes each task's log (``<logs_dir>/*/logs/task_<rank>.log``) with loguru; this sends
    the runner's ``logging`` records there too."""

    def emit(self, record: logging.LogRecord) -> None:
        from loguru import logger

        level = record.levelname if record.levelname in ("DEBUG", "INFO", "WARNING", "ERROR", "CRITICAL") else "INFO"
        where = {"name": record.name, "function": record.funcName, "line": record.lineno}
        logger.patch(lambda r: r.update(where)).opt(exception=record.exc_info).log(level, record.getMessage())


@contextmanager
def _logging_to_task_log():
    """For the task's duration the ``logging`` records go where datatrove's go (the task's log file, and
    the console for the first worker); whatever handlers were there before (imports add some) come back."""
    root = logging.getLogger()
    saved = root.handlers[:], root.level
    root.handlers[:] = [_ToLoguru()]
    root.setLevel(logging.INFO)
    try:
        yield
    finally:
        root.handlers[:] = saved[0]
        root.setLevel(saved[1])


class SynthesizeShard(PipelineStep):
    """Task ``rank`` of ``world_size``: one shard of the run, resumable per episode."""

    name = "synthesize shard"
    type = "lerobot-tag"

    def __init__(self, cfg: SynthesizeConfig, cpu_threads: int | None = None):
        super().__init__()
        self.cfg = cfg
        # Torch threads per task: local workers share the machine's cores, a Slurm task has its
        # --cpus-per-task; left alone, torch starts a thread per core of the machine in each task.
        self.cpu_threads = cpu_threads

    def run(self, data=None, rank: int = 0, world_size: int = 1):
        if world_size != self.cfg.num_shards:
            raise ValueError(f"this pipeline has {world_size} tasks for {self.cfg.num_shards} shards.")
        if self.cpu_threads:
            import torch

            torch.set_num_threads(max(1, min(self.cpu_threads, len(os.sched_getaffinity(0)))))
        with _logging_to_task_log():
            summary = runner.run(shard_config(self.cfg, rank))["summary"]
        for key in ("episodes", "kept", "dropped"):
            self.stat_update(key, value=summary[key], unit="shard")


class MergeShards(PipelineStep):
    """The single task after the shard tasks: ``shard_merge.merge_shards``."""

    name = "merge shards"
    type = "lerobot-tag"

    def __init__(self, cfg: SynthesizeConfig):
        super().__init__()
        self.cfg = cfg

    def run(self, data=None, rank: int = 0, world_size: int = 1):
        with _logging_to_task_log():
            report = merge_shards(self.cfg)
        self.stat_update("kept", value=report["summary"]["kept"], unit="run")


def logs_dir(cfg: SynthesizeConfig) -> Path:
    return Path(cfg.executor.logs_dir) if cfg.executor.logs_dir else cfg.work_dir / "datatrove"


def _absolute(cfg: SynthesizeConfig) -> SynthesizeConfig:
    """Paths as absolute ones: Slurm jobs (and whoever reads the pickled pipeline) may start elsewhere."""
    cfg = copy.deepcopy(cfg)
    cfg.output.work_dir = str(cfg.work_dir.resolve())
    cfg.output.root = str(Path(cfg.output.root).resolve())
    if cfg.dataset.root:
        cfg.dataset.root = str(Path(cfg.dataset.root).resolve())
    if cfg.parse.cache_path:
        cfg.parse.cache_path = str(Path(cfg.parse.cache_path).resolve())
    if cfg.executor.logs_dir:
        cfg.executor.logs_dir = str(Path(cfg.executor.logs_dir).resolve())
    return cfg


def env_command(ex: SlurmExecutorConfig) -> str | None:
    """What makes this package importable in the job: ``--executor.env_command``, else the virtual
    environment (or conda environment) this command runs in."""
    if ex.env_command:
        return ex.env_command
    if sys.prefix != sys.base_prefix and (Path(sys.prefix) / "bin" / "activate").is_file():
        return f"source {Path(sys.prefix) / 'bin' / 'activate'}"
    if (Path(sys.prefix) / "conda-meta").is_dir():
        return f"conda activate {sys.prefix}"
    return None


def build_executors(cfg: SynthesizeConfig, chain: bool = True):
    """(shard executor, merge executor). ``chain``: on Slurm the merge job depends on the shard array."""
    ex, logs = cfg.executor, logs_dir(cfg)
    merge_step = MergeShards(cfg)
    if isinstance(ex, LocalExecutorConfig):
        workers = min(ex.workers, cfg.num_shards)
        threads = max(1, len(os.sched_getaffinity(0)) // workers) if workers > 1 else None
        shards = LocalPipelineExecutor(
            [SynthesizeShard(cfg, threads)], tasks=cfg.num_shards, workers=workers, logging_dir=str(logs / "shards")
        )
        # skip_completed=False: the merge itself knows whether it is done (output.root and its report)
        merge = LocalPipelineExecutor(
            [merge_step], tasks=1, workers=1, logging_dir=str(logs / "merge"), skip_completed=False
        )
        return shards, merge
    if not isinstance(ex, SlurmExecutorConfig):
        raise ValueError(f"unknown executor {ex!r}")
    common = {
        "time": ex.time,
        "partition": ex.partition,
        "mem_per_cpu_gb": ex.mem_per_cpu_gb,
        "qos": ex.qos,  # datatrove leaves an empty qos out of the script
        "env_command": env_command(ex),
        "sbatch_args": dict(ex.sbatch_args),
    }
    shards = SlurmPipelineExecutor(
        [SynthesizeShard(cfg, ex.cpus_per_task)],
        tasks=cfg.num_shards,
        workers=ex.workers,
        cpus_per_task=ex.cpus_per_task,
        gpus_per_task=ex.gpus_per_task,
        job_name=ex.job_name,
        logging_dir=str(logs / "shards"),
        **common,
    )
    merge = SlurmPipelineExecutor(
        [merge_step],
        tasks=1,
        workers=1,
        cpus_per_task=ex.cpus_per_task,
        gpus_per_task=0,
        job_name=f"{ex.job_name}_merge",
        logging_dir=str(logs / "merge"),
        skip_completed=False,
        depends=shards if chain else None,
        **common,
    )
    return shards, merge


def write_slurm_script(executor: SlurmPipelineExecutor) -> list[str] | None:
    """What ``SlurmPipelineExecutor.launch_job`` writes before it calls ``sbatch``: the pickled executor
    that the job loads, the ranks to run and ``launch_script.slurm``. Returns the ``sbatch`` commands that
    would submit it, or None when every task is already complete."""
    ranks = executor.get_incomplete_ranks()
    if not ranks:
        return None
    pik = executor.logging_dir.resolve_paths("executor.pik")
    with executor.logging_dir.open("executor.pik", "wb") as f:
        dill.dump(executor, f, fmode=dill.CONTENTS_FMODE)
    executor.save_executor_as_json()
    with executor.logging_dir.open("ranks_to_run.json", "w") as f:
        json.dump(ranks, f)
    jobs = math.ceil(len(ranks) / executor.tasks_per_job)
    max_array = min(jobs, executor.max_array_size) if executor.max_array_size != -1 else jobs
    script = executor.get_launch_file_contents(
        executor.get_sbatch_args(max_array), f"srun -l -n {executor.nodes_per_task} launch_pickled_pipeline {pik}"
    )
    with executor.logging_dir.open("launch_script.slurm", "w") as f:
        f.write(script)
    path = executor.logging_dir.resolve_paths("launch_script.slurm")
    return [f"sbatch --export=ALL,RUN_OFFSET={k} {path}" for k in range(math.ceil(jobs / max_array))]


def run_distributed(cfg: SynthesizeConfig) -> dict | None:
    """Run (local) or submit (Slurm) the shard tasks and the merge. Returns the run report once the output
    is merged, None for Slurm (the jobs finish later; rerun the command to resubmit what is unfinished)."""
    cfg = _absolute(cfg)
    out_root = Path(cfg.output.root)
    fingerprint = cfg.fingerprint()
    if (done := runner.finished_or_free(out_root, fingerprint)) is not None:
        return done
    if cfg.masks == "dataset" and cfg.dataset.root:  # a dataset without the masks fails here, not in each task
        from lerobot_tag.datasets import episode_io

        source = episode_io.open_source(cfg.dataset.repo_id, cfg.dataset.root)
        source_masks.locate(source, episode_io.resolve_cameras(cfg.camera_list, source))
    cfg.work_dir.mkdir(parents=True, exist_ok=True)
    runner.check_or_write_fingerprint(cfg.work_dir, fingerprint)
    ex = cfg.executor

    if isinstance(ex, LocalExecutorConfig):
        shards, merge = build_executors(cfg)
        work = runner.WorkDir(cfg.work_dir)
        work.lock()
        try:
            shards.run()
            if todo := shards.get_incomplete_ranks():
                raise RuntimeError(
                    f"shard tasks {todo} did not finish (their logs: {logs_dir(cfg) / 'shards' / 'logs'}); "
                    "rerun the same command to resume them."
                )
            merge.run()
        finally:
            work.unlock()
        return json.loads((out_root / runner.REPORT_NAME).read_text())

    if ex.dry_run:
        shards, merge = build_executors(cfg, chain=False)
        shard_cmds, merge_cmds = write_slurm_script(shards), write_slurm_script(merge)
        lines = ["dry run: nothing submitted."]
        if shard_cmds:
            lines += ["# the shard array:", *shard_cmds]
        lines += [
            "# then the merge, after the shard jobs succeeded (--dependency=afterok:<shard job ids>):",
            *merge_cmds,
        ]
        print("\n".join(lines))
        return None
    if shutil.which("sbatch") is None:
        raise RuntimeError(
            "sbatch was not found: submit from a Slurm login node, or add --executor.dry_run=true to write the "
            "job scripts and submit them yourself."
        )
    shards, merge = build_executors(cfg)
    merge.run()  # submits the shard array first (it is the merge's dependency), then the merge job
    array = f"the shard array (job {shards.job_id}) and " if shards.job_id != -1 else "(every shard was finished) "
    print(f"submitted {array}the merge (job {merge.job_id}); the output appears at {out_root}. Logs: {logs_dir(cfg)}.")
    return None
