"""Where an attention run's numbers came from: the checkpoint's hashes, the software, the checkout
(the experiment's provenance helpers, measured in this process, whose torch threads ran the capture)."""

from __future__ import annotations

import platform
from pathlib import Path

import torch

from ..reporting.provenance import git_state, sha256_file, software_versions

REPO = Path(__file__).resolve().parents[2]


def _sha256(path: Path) -> str | None:
    return sha256_file(path) if path.is_file() else None


def provenance(policy_path: Path) -> dict:
    policy_path = Path(policy_path)
    return {
        "policy_sha256": _sha256(policy_path / "model.safetensors"),
        "train_config_sha256": _sha256(policy_path / "train_config.json"),
        "software": software_versions(),
        "git": git_state(REPO, package=True),
        "machine": platform.machine(),
        "torch_threads": torch.get_num_threads(),
    }
