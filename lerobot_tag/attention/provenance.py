"""Where an attention run's numbers came from: the checkpoint's hashes, the software, the checkout."""

from __future__ import annotations

import hashlib
import platform
import subprocess
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import torch

PACKAGES = ("lerobot", "torch", "mujoco", "transformers", "lerobot_policy_tag")


def sha256_file(path: Path) -> str | None:
    if not path.is_file():
        return None
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _version(name: str) -> str | None:
    try:
        return version(name)
    except PackageNotFoundError:
        return None


def git_state(repo: Path | None = None) -> dict:
    """HEAD of the checkout this package runs from, whether tracked files differ from it, and whether the
    package's own files (untracked ones too) do: the code that made the numbers is that commit's only if not."""
    repo = repo or Path(__file__).resolve().parents[2]

    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True, text=True,
                              timeout=30).stdout.strip()

    try:
        return {"commit": git("rev-parse", "HEAD"), "dirty": bool(git("status", "--porcelain", "--untracked-files=no")),
                "package_dirty": bool(git("status", "--porcelain", "--", "lerobot_tag"))}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None, "package_dirty": None}


def provenance(policy_path: Path) -> dict:
    policy_path = Path(policy_path)
    return {
        "policy_sha256": sha256_file(policy_path / "model.safetensors"),
        "train_config_sha256": sha256_file(policy_path / "train_config.json"),
        "software": {name: _version(name) for name in PACKAGES},
        "git": git_state(),
        "machine": platform.machine(),
        "torch_threads": torch.get_num_threads(),
    }
