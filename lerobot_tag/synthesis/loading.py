"""Loading models by hub id or local path, with errors that say what to do offline."""

from __future__ import annotations

import os
from pathlib import Path


def resolve_device(device: str) -> str:
    if device != "auto":
        return device
    import torch

    return "cuda" if torch.cuda.is_available() else "cpu"


def load_pretrained(cls, model: str, role: str, **kwargs):
    """``cls.from_pretrained(model)``; a failure names the ``--models.<role>`` flag and the offline fix."""
    if not model:
        raise ValueError(f"--models.{role} is empty; give a hub id or a local model directory.")
    path = Path(model).expanduser()
    if not path.exists() and model.startswith((".", "/", "~")):
        raise FileNotFoundError(f"--models.{role}={model!r}: no such directory.")
    try:
        return cls.from_pretrained(str(path) if path.exists() else model, **kwargs)
    except OSError as e:
        offline = os.environ.get("HF_HUB_OFFLINE") == "1"
        hint = "HF_HUB_OFFLINE=1 is set, so hub ids only work if already cached; " if offline else ""
        raise OSError(
            f"Could not load the {role} model {model!r} with {cls.__name__}: {e}\n"
            f"Fix: {hint}download it once (huggingface-cli download {model}) or pass a local directory "
            f"with --models.{role}=/path/to/model."
        ) from e
