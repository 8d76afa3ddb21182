"""Where an evaluation cell's numbers came from: the checkpoint, its training config, the software, the machine.

A cell's JSON carries this under ``provenance`` so that a report can refuse to pool cells of one
training run that came from different checkpoints (a retrained seed does not reproduce its first
checkpoint bit for bit) and can say which software made its numbers. Cells written before this was
recorded carry ``{"status": "unrecorded"}``; such a cell never counts as matching a recorded checkpoint.

The training config's hash is the sha256 of the checkpoint's ``train_config.json`` as written (raw
bytes, not canonicalised): ``sha256sum`` reproduces it, and a rewritten file is a different file.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import platform
import subprocess
import sys
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from .layout import cell_name

UNRECORDED = "unrecorded"
# Written by the experiment's train stage into a checkpoint trained from a base (lerobot_tag/pretraining): the base's
# path, sha256 and recipe, so that every cell and sensitivity evaluated from the checkpoint names its base.
BASE_RECORD = "base_checkpoint.json"
PACKAGES = ("lerobot", "torch", "mujoco", "transformers", "lerobot_policy_tag")
_THREADS = "import torch; print(torch.get_num_threads())"
logger = logging.getLogger(__name__)


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def checkpoint(pretrained_model: Path, output_dir: Path) -> dict:
    """The weights' and the training config's sha256, and the checkpoint's path: relative to ``output_dir``
    when it lies there, else as given (a kept checkpoint, relative to the repository); with the base checkpoint
    the run started from (its path and sha256, :data:`BASE_RECORD`) when it started from one."""
    pretrained_model, output_dir = Path(pretrained_model), Path(output_dir)
    inside = pretrained_model.resolve().is_relative_to(output_dir.resolve())
    path = Path(os.path.relpath(pretrained_model, output_dir)) if inside else pretrained_model
    out = {
        "checkpoint": {"sha256": sha256_file(pretrained_model / "model.safetensors"), "path": path.as_posix()},
        "train_config_sha256": sha256_file(pretrained_model / "train_config.json"),
    }
    base = pretrained_model / BASE_RECORD
    if base.is_file():
        out["base_checkpoint"] = json.loads(base.read_text())
    return out


def software_versions(extra: tuple[str, ...] = ()) -> dict[str, str | None]:
    """The installed versions of ``PACKAGES`` and of ``extra`` distributions (None: not installed)."""
    out = {}
    for name in (*PACKAGES, *extra):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def git_state(repo: Path, package: bool = False) -> dict:
    """HEAD of the checkout this package runs from (null outside one) and whether tracked files differ from it;
    with ``package``, also whether the package's own files (untracked ones too) do: the code that made the
    numbers is that commit's only if not. Every caller records numbers with it, so a dirty state is warned of
    here: the state is read once, when recording starts, and committing later does not clear the mark."""

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", str(repo), *args], check=True, capture_output=True, text=True, timeout=30
        ).stdout.strip()

    try:
        state = {
            "commit": git("rev-parse", "HEAD"),
            "dirty": bool(git("status", "--porcelain", "--untracked-files=no")),
        }
        if package:
            package_dir = str(Path(__file__).resolve().parents[1])
            state["package_dirty"] = bool(git("status", "--porcelain", "--", package_dir))
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None, **({"package_dirty": None} if package else {})}
    if state["dirty"] or state.get("package_dirty"):
        logger.warning(
            "the checkout differs from commit %s: the numbers recorded now will be marked dirty "
            "(not reproducible from a commit). Commit or stash the changes, then rerun.",
            state["commit"][:10],
        )
    return state


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def eval_threads() -> int | None:
    """``torch.get_num_threads()`` in a child of this interpreter with this environment: what the
    ``lerobot-eval`` subprocess (same venv, same environment, no thread setting of its own) gets."""
    try:
        out = subprocess.run(
            [sys.executable, "-c", _THREADS], check=True, capture_output=True, text=True, env=os.environ, timeout=120
        )
        return int(out.stdout.split()[-1])
    except (OSError, subprocess.SubprocessError, ValueError, IndexError):
        return None


def environment() -> dict:
    """The software and machine part, the same for every cell of one evaluation stage (measure it once)."""
    return {
        "software": software_versions(),
        "git": git_state(Path(__file__).resolve().parent),
        "cpu": cpu_model(),
        "torch_threads": eval_threads(),
        "torch_threads_how": (
            "torch.get_num_threads() in a child process of the evaluating interpreter, same "
            f"environment (OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')})"
        ),
    }


def collect(pretrained_model: Path, output_dir: Path, env: dict | None = None) -> dict:
    """The ``provenance`` of a cell evaluated from ``pretrained_model``; ``env`` is an earlier ``environment()``."""
    return {"status": "recorded", **checkpoint(pretrained_model, output_dir), **(env or environment())}


def checkpoint_sha(cell: dict) -> str | None:
    """The cell's checkpoint sha256, or None when it was not recorded."""
    return ((cell.get("provenance") or {}).get("checkpoint") or {}).get("sha256")


def _cell_name(c: dict) -> str:
    return f"{c['run']}/{c['setting']['name']}/{cell_name(c['guidance_scale'], c['uncond_mode'])}"


def check_one_checkpoint(cells: list[dict]) -> None:
    """Raise when one training run's cells of one setting come from different checkpoints, or some from a
    recorded checkpoint and some from an unrecorded one (which cannot be shown to be the same)."""
    groups: dict[tuple, dict[str | None, list[dict]]] = {}
    for c in cells:
        key = (c["setting"]["name"], c["counterfactual_prob"], c["train_seed"])
        groups.setdefault(key, {}).setdefault(checkpoint_sha(c), []).append(c)
    for (setting, _, _), by_sha in sorted(groups.items(), key=lambda kv: str(kv[0])):
        if len(by_sha) < 2:
            continue
        (sha_a, a), (sha_b, b) = sorted(by_sha.items(), key=lambda kv: (kv[0] is None, kv[0] or ""))[:2]
        raise ValueError(
            f"Refusing to pool the cells of {a[0]['run']} on {setting}: they come from different checkpoints. "
            f"{', '.join(map(_cell_name, a))} from sha256 {sha_a}; {', '.join(map(_cell_name, b))} from "
            f"{'an unrecorded checkpoint' if sha_b is None else 'sha256 ' + sha_b}. Re-evaluate the stale cells "
            "with the current checkpoint (delete their JSON and rerun the eval stage) or remove them."
        )


def describe(cell: dict) -> dict[str, str]:
    """A cell's provenance as the page shows it: short hashes, one line per part, ``unrecorded`` for a gap."""
    p = cell.get("provenance") or {}

    def short(sha: str | None) -> str:
        return f"`{sha[:12]}`" if sha else UNRECORDED

    def known(value, fmt) -> str:
        return UNRECORDED if value in (None, UNRECORDED) else fmt(value)

    git = p.get("git")
    later = " (backfilled)" if p.get("status") == "backfilled" and checkpoint_sha(cell) else ""
    return {
        "checkpoint": short(checkpoint_sha(cell)) + later,
        "train config": short(p.get("train_config_sha256")),
        "software": known(p.get("software"), lambda s: ", ".join(f"{k} {v}" for k, v in s.items())),
        "commit": known(
            git,
            lambda g: (
                "not a git checkout"
                if g.get("commit") is None
                else f"`{g['commit'][:10]}`" + (" (dirty)" if g.get("dirty") else "")
            ),
        ),
        "CPU": known(p.get("cpu"), str),
        "torch threads": known(p.get("torch_threads"), str),
    }
