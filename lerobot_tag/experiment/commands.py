"""The experiment's steps as the project's and LeRobot's own CLIs, each resumable.

Each step checks for its finished output first (a dataset's ``meta/info.json``, a training run's
final checkpoint, an evaluation's result JSON), so rerunning the experiment continues where it stopped.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from ..reporting.provenance import sha256_file

BIN = Path(sys.executable).parent


def run_cli(cmd: list[str], log: Path, append: bool = False) -> None:
    """Run a CLI with its output in ``log``; on failure show the log's tail and stop."""
    print(f"$ {' '.join(cmd)}", flush=True)
    log.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    with open(log, "a" if append else "w") as f:
        result = subprocess.run(cmd, check=False, stdout=f, stderr=subprocess.STDOUT, env=os.environ)
    print(f"  done in {time.time() - t0:.0f} s (log: {log})", flush=True)
    if result.returncode != 0:
        print(log.read_text()[-4000:], file=sys.stderr)
        raise SystemExit(f"command failed ({result.returncode}): {Path(cmd[0]).name}")


def dataset_ready(root: Path) -> bool:
    return (root / "meta" / "info.json").is_file()


def record(
    root: Path,
    repo_id: str,
    env_args: list[str],
    num_episodes: int,
    noise_std: float,
    seed: int,
    log: Path,
    stream_storage: str = "sidecar",
    target_mask: bool = False,
) -> None:
    """Scripted-expert demonstrations with the ``_erased`` stream of the front camera (what the swap step
    reads), and with ``target_mask`` its target mask too (what inpainting needs)."""
    if dataset_ready(root):
        info = json.loads((root / "meta" / "info.json").read_text())
        if info["total_episodes"] >= num_episodes:
            return
    resume = ["--resume=true"] if dataset_ready(root) else []
    run_cli(
        [
            str(BIN / "lerobot-tag-record"),
            *env_args,
            "--counterfactual=false",
            "--env.erased=true",
            *(["--env.target_mask=true"] if target_mask else []),
            "--env.stream_cameras=[front]",
            f"--num_episodes={num_episodes}",
            f"--noise_std={noise_std}",
            f"--stream_storage={stream_storage}",
            f"--root={root}",
            f"--repo_id={repo_id}",
            f"--seed={seed}",
            *resume,
        ],
        log,
    )


def inpaint(source: Path, repo_id: str, root: Path, method: str, log: Path) -> None:
    """The recording's front-camera target masks, dilated and inpainted by ``method`` (``lerobot-tag-synthesize
    --masks=dataset``, no verification: the masks are exact), into a byte-for-byte copy of the recording whose
    frame store holds the inpainted ``_erased`` frames instead of the rendered ones."""
    from ..synthesis.runner import REPORT_NAME  # written last, when the output is complete

    if (root / REPORT_NAME).is_file():
        return
    run_cli(
        [
            str(BIN / "lerobot-tag-synthesize"),
            f"--dataset.repo_id={repo_id}",
            f"--dataset.root={source}",
            f"--output.root={root}",
            f"--output.repo_id={repo_id}",
            "--cameras=front",
            "--masks=dataset",
            "--streams=erased",
            f"--inpaint.backend={method}",
            "--verify.enabled=false",
            "--output.stream_storage=sidecar",
            "--output.copy_source=true",
        ],
        log,
    )


def final_checkpoint(train_dir: Path, steps: int) -> Path:
    return train_dir / "checkpoints" / f"{steps:06d}" / "pretrained_model"


def has_weights(pretrained_model: Path | None) -> bool:
    return pretrained_model is not None and (pretrained_model / "model.safetensors").is_file()


def archive(pretrained_model: Path, dest: Path) -> Path:
    """Copy a finished run's ``pretrained_model`` folder to ``dest`` (a committed folder), so that the run can
    be evaluated after ``output_dir`` is gone. Written to a sibling first and renamed, so ``dest`` is either
    absent or complete; the weights' bytes are checked against the source before the rename."""
    if has_weights(dest):
        return dest
    tmp = dest.with_name(f".{dest.name}.partial")
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(pretrained_model, tmp)
    if sha256_file(tmp / "model.safetensors") != sha256_file(pretrained_model / "model.safetensors"):
        shutil.rmtree(tmp)
        raise SystemExit(f"copying {pretrained_model} to {dest} changed its weights; nothing was kept")
    shutil.rmtree(dest, ignore_errors=True)  # an earlier copy without weights
    tmp.rename(dest)
    print(f"  kept {pretrained_model} as {dest}", flush=True)
    return dest


def check_base(train_dir: Path, base: dict | None) -> None:
    """Record the base checkpoint a run starts from (``<train_dir>.base.json``, beside the folder lerobot-train may
    clear) before it trains; a run resumed from a checkpoint must start from the base it started from (or from
    none, if it had none), since resuming it from another would mix two starting points in one run."""
    record = train_dir.with_name(f"{train_dir.name}.base.json")
    before = json.loads(record.read_text()) if record.is_file() else None
    started = (train_dir / "checkpoints" / "last").exists()
    if started and (before or {}).get("sha256") != (base or {}).get("sha256"):

        def name(b: dict | None) -> str:
            return "random weights" if b is None else f"base {b['path']} (sha256 {b['sha256'][:12]})"

        raise SystemExit(
            f"{train_dir} was started from {name(before)} and would now resume from {name(base)}; delete {train_dir} "
            "to train it again from the configured start."
        )
    if base is None:
        record.unlink(missing_ok=True)
    else:
        write_json_atomic(record, base)


def train(train_dir: Path, steps: int, train_args: list[str], log: Path) -> Path:
    """``lerobot-train``; resumes from ``checkpoints/last`` when an earlier run was cut off."""
    done = final_checkpoint(train_dir, steps)
    if has_weights(done):
        return done
    last = train_dir / "checkpoints" / "last" / "pretrained_model" / "train_config.json"
    if last.is_file():
        # --steps may exceed the saved run's: resuming then extends it.
        cmd = [str(BIN / "lerobot-train"), f"--config_path={last}", "--resume=true", f"--steps={steps}"]
    else:
        shutil.rmtree(train_dir, ignore_errors=True)  # cut off before its first checkpoint
        cmd = [str(BIN / "lerobot-train"), *train_args, f"--steps={steps}", f"--output_dir={train_dir}"]
    run_cli(cmd, log, append=True)  # a resumed run keeps the earlier part of its log
    if not has_weights(done):
        raise SystemExit(f"lerobot-train finished without {done}; see {log}")
    return done


def evaluate(
    checkpoint: Path,
    eval_dir: Path,
    env_args: list[str],
    policy_args: list[str],
    n_episodes: int,
    batch_size: int,
    seed: int,
    log: Path,
) -> tuple[dict, list[dict]]:
    """``lerobot-eval`` on held-out seeds; returns its ``eval_info.json`` and the env's per-episode
    grounding metrics (``--env.metrics_path``), the episodes lerobot-eval started only."""
    shutil.rmtree(eval_dir, ignore_errors=True)
    eval_dir.mkdir(parents=True)
    metrics = eval_dir / "metrics.jsonl"
    run_cli(
        [
            str(BIN / "lerobot-eval"),
            f"--policy.path={checkpoint}",
            "--policy.device=cpu",
            *policy_args,
            *env_args,
            f"--env.metrics_path={metrics}",
            f"--eval.n_episodes={n_episodes}",
            f"--eval.batch_size={min(batch_size, n_episodes)}",
            # one process: async envs start a renderer per env, far slower on a few cores
            "--eval.use_async_envs=false",
            f"--seed={seed}",
            f"--output_dir={eval_dir}",
        ],
        log,
    )
    info = json.loads((eval_dir / "eval_info.json").read_text())
    rows = [json.loads(line) for line in metrics.read_text().splitlines() if line.strip()]
    rows = [r for r in rows if r.get("rollout_start")]
    if len(rows) != n_episodes:
        raise SystemExit(f"{metrics} holds {len(rows)} started episodes, expected {n_episodes}")
    return info, rows


def write_json_atomic(path: Path, obj) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(obj, indent=1) + "\n")
    os.replace(tmp, path)
