"""Strict checkpoint loading for every TAG policy: weights load, or the load fails with the reason.

LeRobot's ``PI0Policy`` and ``PI05Policy.from_pretrained`` return random weights when
``model.safetensors`` cannot be found and only warn on mismatched keys; a TAG policy never does.
"""

from __future__ import annotations

from pathlib import Path

from torch import nn

SAFETENSORS_FILE = "model.safetensors"


def resolve_weights_file(pretrained_name_or_path: str | Path, hub_kwargs: dict) -> str:
    """The local path of ``model.safetensors`` in a directory or hub repo; a clear error otherwise."""
    path = Path(pretrained_name_or_path)
    if path.is_dir():
        weights = path / SAFETENSORS_FILE
        if not weights.is_file():
            raise FileNotFoundError(f"{weights} not found: {path} is not a saved policy (no {SAFETENSORS_FILE}).")
        return str(weights)
    from huggingface_hub import hf_hub_download

    try:
        return hf_hub_download(
            repo_id=str(pretrained_name_or_path),
            filename=SAFETENSORS_FILE,
            **{k: v for k, v in hub_kwargs.items() if k != "resume_download"},
        )
    except Exception as e:
        raise FileNotFoundError(
            f"could not get {SAFETENSORS_FILE} of {pretrained_name_or_path!r} ({type(e).__name__}: {e}). "
            "Give a local checkpoint directory, or check the repo id and your connection."
        ) from e


def read_weights(path: str) -> dict:
    """The tensors of a ``model.safetensors``; an empty or truncated file is an error naming it."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    try:
        return load_file(path)
    except (SafetensorError, OSError) as e:
        size = Path(path).stat().st_size if Path(path).exists() else None
        raise ValueError(
            f"{path} is not a readable safetensors file ({size} bytes; {e}): it is empty or truncated, e.g. by an "
            "interrupted save or download. Save the checkpoint again, or delete it and download it again."
        ) from e


def untied_missing_keys(module: nn.Module, missing: list[str], loaded) -> list[str]:
    """Missing keys that matter: not tied aliases of loaded tensors (safetensors stores shared tensors
    once) and not language-model heads, which these policies never use (openpi conversions drop them)."""
    loaded = set(loaded)
    tensors = module.state_dict(keep_vars=True)
    loaded_ptrs = {tensors[k].data_ptr() for k in loaded if k in tensors}
    return [k for k in missing if tensors[k].data_ptr() not in loaded_ptrs and not k.endswith("lm_head.weight")]


def load_strict(policy: nn.Module, state_dict: dict, source: str, model_size: str, strict: bool = True) -> None:
    """Load ``state_dict`` into ``policy``; missing (untied) or unexpected keys are an error naming them."""
    missing, unexpected = policy.load_state_dict(state_dict, strict=False)
    missing = untied_missing_keys(policy, missing, loaded=state_dict.keys())
    if missing or unexpected:
        message = (
            f"checkpoint {source} does not match {policy.name} (model_size={model_size}): "
            f"{len(missing)} missing keys {missing[:5]}, {len(unexpected)} unexpected keys {unexpected[:5]}. "
            "Check --policy.model_size."
        )
        if strict:
            raise ValueError(message)
        import logging

        logging.getLogger(__name__).warning(message)
