"""A base policy checkpoint (pi0, pi05, smolvla) as a TAG checkpoint with TAG processors, for fine-tuning.

``lerobot-train`` fine-tunes with the processors saved beside the weights it starts from. A base
checkpoint's preprocessor has no counterfactual swap step, so ``--policy.type=tag_pi0
--policy.pretrained_path=lerobot/pi0_base`` would train without the calibration (TAG policies refuse
such batches). This writes the base weights unchanged under the TAG config, next to processors built
by the TAG type's processor factory with the source preprocessor's normalization stats, so a converted
fine-tuned checkpoint (``lerobot/pi05_libero``) evaluates as it is; ``lerobot-train`` replaces them
with the training dataset's. Each policy's ``convert`` module is the command line for its type.
"""

import json
import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from safetensors.torch import load_file
from torch import Tensor

from lerobot.configs import parser

NORMALIZER_STEP = "normalizer_processor"  # LeRobot's registry name of NormalizerProcessorStep


@dataclass
class ConvertConfig:
    pretrained_path: str = ""  # a base (or TAG) checkpoint: hub id or local directory
    output_dir: str = ""

    def __post_init__(self):
        if not self.pretrained_path or not self.output_dir:
            raise ValueError("--pretrained_path (the base checkpoint) and --output_dir are required.")


def _checkpoint_file(pretrained_path: str, filename: str) -> Path | None:
    """A file of a local checkpoint folder or a hub repo; None where it has none."""
    local = Path(pretrained_path)
    if local.is_dir():
        return local / filename if (local / filename).is_file() else None
    from huggingface_hub import hf_hub_download
    from huggingface_hub.errors import EntryNotFoundError

    try:
        return Path(hf_hub_download(pretrained_path, filename))
    except EntryNotFoundError:
        return None


def source_stats(pretrained_path: str) -> dict[str, dict[str, Tensor]] | None:
    """The normalization stats of the checkpoint's saved preprocessor (its normalizer step's state file),
    read without building that pipeline (which would fetch the base's tokenizer); None without one."""
    config = _checkpoint_file(pretrained_path, "policy_preprocessor.json")
    if config is None:
        return None
    for step in json.loads(config.read_text()).get("steps", []):
        if step.get("registry_name") == NORMALIZER_STEP and step.get("state_file"):
            state_file = _checkpoint_file(pretrained_path, step["state_file"])
            if state_file is None:
                raise FileNotFoundError(
                    f"{pretrained_path}'s preprocessor names {step['state_file']}, which is "
                    "missing; download the whole checkpoint."
                )
            stats: dict[str, dict[str, Tensor]] = {}
            for flat, tensor in load_file(str(state_file)).items():
                key, stat = flat.rsplit(".", 1)
                stats.setdefault(key, {})[stat] = tensor
            return stats
    return None


def convert_checkpoint(cfg: ConvertConfig, policy_cls, make_processors: Callable, config=None) -> Path:
    """``config`` replaces the checkpoint's (e.g. a small model size, which a base config cannot name)."""
    policy = policy_cls.from_pretrained(cfg.pretrained_path, config=config)  # base configs become TAG configs
    out = Path(cfg.output_dir)
    policy.save_pretrained(out)
    stats = source_stats(cfg.pretrained_path)
    if stats is None:
        logging.warning(
            "%s has no saved normalization stats: the converted processors normalize nothing until "
            "lerobot-train fills in a dataset's.",
            cfg.pretrained_path,
        )
    pre, post = make_processors(policy.config, dataset_stats=stats)
    pre.save_pretrained(out)
    post.save_pretrained(out)
    return out


def convert_commands(policy_cls, make_processors: Callable) -> tuple[Callable[..., Path], Callable[[], None]]:
    """``(convert, main)`` of a TAG type's ``convert`` module: ``convert(cfg, config=None)`` and the
    ``python -m lerobot_tag.policies.<type>.convert`` command line."""

    def convert(cfg: ConvertConfig, config=None) -> Path:
        return convert_checkpoint(cfg, policy_cls, make_processors, config=config)

    @parser.wrap()
    def convert_cli(cfg: ConvertConfig) -> None:
        out = convert(cfg)
        print(
            f"{policy_cls.name} checkpoint with {policy_cls.name} processors at {out}; "
            f"train with lerobot-train --policy.path={out}"
        )

    def main() -> None:
        logging.basicConfig(level=logging.INFO)
        convert_cli()

    return convert, main
