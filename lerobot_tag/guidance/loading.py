"""Strict checkpoint loading for every TAG policy: weights load, or the load fails with the reason.

LeRobot's ``PI0Policy`` and ``PI05Policy.from_pretrained`` return random weights when
``model.safetensors`` cannot be found and only warn on mismatched keys; a TAG policy never does.
"""

from __future__ import annotations

from pathlib import Path

from torch import nn

SAFETENSORS_FILE = "model.safetensors"


def check_checkpoint_dir(pretrained_name_or_path: str | Path) -> None:
    """A local directory that is a training run's output folder, not a saved policy, is named with the folder
    to give instead (``lerobot-train`` writes the policy to ``checkpoints/<step>/pretrained_model``)."""
    path = Path(pretrained_name_or_path)
    if not path.is_dir() or (path / "config.json").is_file():
        return
    candidates = [path / "checkpoints" / "last" / "pretrained_model", path / "pretrained_model"]
    found = next((c for c in candidates if (c / "config.json").is_file()), None)
    if found is not None:
        raise FileNotFoundError(
            f"{path} is a training output folder, not a saved policy (it has no config.json): give "
            f"--policy.path={found} (the last checkpoint; checkpoints/<step>/pretrained_model for another)."
        )
    raise FileNotFoundError(f"{path} has no config.json: it is not a saved policy (a folder save_pretrained wrote).")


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
    once) and not language-model heads, which these policies never use (openpi conversions drop them;
    tests/policy/test_checkpoint.py proves a chunk unchanged without them)."""
    loaded = set(loaded)
    tensors = module.state_dict(keep_vars=True)
    loaded_ptrs = {tensors[k].data_ptr() for k in loaded if k in tensors}
    return [k for k in missing if tensors[k].data_ptr() not in loaded_ptrs and not k.endswith("lm_head.weight")]


def _shape(t) -> tuple[int, ...]:
    return tuple(t.shape)


def check_state_dict(policy: nn.Module, state_dict: dict, source: str, model_size: str) -> list[str]:
    """The problems of loading ``state_dict`` into ``policy``, before anything is loaded: tensors of another
    shape (a checkpoint of another configuration) apart from names that do not match (a file written by
    other code, or edited or damaged), each with its fix."""
    own = policy.state_dict()
    missing = untied_missing_keys(policy, [k for k in own if k not in state_dict], loaded=state_dict.keys())
    unexpected = [k for k in state_dict if k not in own]
    shapes = [k for k in state_dict if k in own and _shape(state_dict[k]) != _shape(own[k])]
    problems = []
    if shapes:
        listed = ", ".join(f"{k} {_shape(state_dict[k])} (this policy: {_shape(own[k])})" for k in shapes[:3])
        problems.append(
            f"{len(shapes)} tensors of {source} have other shapes than {policy.name} (model_size={model_size}) "
            f"builds: {listed}. The checkpoint was saved by another configuration: check --policy.model_size and "
            "the fields that set shapes (chunk_size, max_action_dim, max_state_dim, image_resolution), or load "
            "it with the config saved beside it."
        )
    if missing or unexpected:
        problems.append(
            f"{source} does not name the tensors {policy.name} has: {len(missing)} missing {missing[:5]}, "
            f"{len(unexpected)} unexpected {unexpected[:5]}. A model size changes shapes, not names, so this file "
            "was written by other code or edited or damaged: save the checkpoint again from its policy (or "
            "convert a base checkpoint with the type's convert module)."
        )
    return problems


def load_strict(policy: nn.Module, state_dict: dict, source: str, model_size: str, strict: bool = True) -> None:
    """Load ``state_dict`` into ``policy``; other shapes, missing (untied) or unexpected keys are an error
    naming them, raised before anything is loaded."""
    problems = check_state_dict(policy, state_dict, source, model_size)
    if problems and strict:
        raise ValueError(" ".join(problems))
    if problems:
        import logging

        logging.getLogger(__name__).warning(" ".join(problems))
        own = policy.state_dict()
        state_dict = {k: v for k, v in state_dict.items() if k in own and _shape(v) == _shape(own[k])}
    policy.load_state_dict(state_dict, strict=False)
