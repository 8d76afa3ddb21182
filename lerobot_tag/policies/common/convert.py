"""A base policy checkpoint (pi0, pi05, smolvla) as a TAG checkpoint with TAG processors, for fine-tuning.

``lerobot-train`` fine-tunes with the processors saved beside the weights it starts from. A base
checkpoint's preprocessor has no counterfactual swap step, so ``--policy.type=tag_pi0
--policy.pretrained_path=lerobot/pi0_base`` would train without the calibration (TAG policies refuse
such batches). This writes the base weights unchanged under the TAG config, next to processors built
by the TAG type's processor factory; ``lerobot-train`` fills in the dataset's normalization stats.
Each policy's ``convert`` module is the command line for its type.
"""

import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from lerobot.configs import parser


@dataclass
class ConvertConfig:
    pretrained_path: str = ""  # a base (or TAG) checkpoint: hub id or local directory
    output_dir: str = ""

    def __post_init__(self):
        if not self.pretrained_path or not self.output_dir:
            raise ValueError("--pretrained_path (the base checkpoint) and --output_dir are required.")


def convert_checkpoint(cfg: ConvertConfig, policy_cls, make_processors: Callable, config=None) -> Path:
    """``config`` replaces the checkpoint's (e.g. a small model size, which a base config cannot name)."""
    policy = policy_cls.from_pretrained(cfg.pretrained_path, config=config)  # base configs become TAG configs
    out = Path(cfg.output_dir)
    policy.save_pretrained(out)
    pre, post = make_processors(policy.config)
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
        print(f"{policy_cls.name} checkpoint with {policy_cls.name} processors at {out}; "
              f"train with lerobot-train --policy.path={out}")

    def main() -> None:
        logging.basicConfig(level=logging.INFO)
        convert_cli()

    return convert, main
