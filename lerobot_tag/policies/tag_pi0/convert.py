"""A pi0 checkpoint as a tag_pi0 checkpoint, with tag_pi0's processors, for fine-tuning.

    python -m lerobot_tag.policies.tag_pi0.convert --pretrained_path=lerobot/pi0_base \
        --output_dir=checkpoints/tag_pi0_base
    lerobot-train --policy.path=checkpoints/tag_pi0_base --dataset.repo_id=... --policy.counterfactual_prob=0.1

``lerobot-train`` fine-tunes with the processors saved beside the weights it starts from. A pi0
checkpoint's preprocessor has no counterfactual swap step, so ``--policy.type=tag_pi0
--policy.pretrained_path=lerobot/pi0_base`` would train without the calibration (tag_pi0 refuses such
batches). This writes the pi0 weights unchanged under a ``tag_pi0`` config, next to processors built by
``make_tag_pi0_pre_post_processors``; ``lerobot-train`` fills in the dataset's normalization stats.
"""

import logging
from dataclasses import dataclass
from pathlib import Path

from lerobot.configs import parser

from .configuration_tag_pi0 import TAGPI0Config
from .modeling_tag_pi0 import TAGPI0Policy
from .processor_tag_pi0 import make_tag_pi0_pre_post_processors


@dataclass
class ConvertConfig:
    pretrained_path: str = ""  # a pi0 (or tag_pi0) checkpoint: hub id or local directory
    output_dir: str = ""

    def __post_init__(self):
        if not self.pretrained_path or not self.output_dir:
            raise ValueError("--pretrained_path (the pi0 checkpoint) and --output_dir are required.")


def convert(cfg: ConvertConfig, config: TAGPI0Config | None = None) -> Path:
    """``config`` replaces the checkpoint's (e.g. a small model size, which a pi0 config cannot name)."""
    policy = TAGPI0Policy.from_pretrained(cfg.pretrained_path, config=config)  # pi0 configs become tag_pi0
    out = Path(cfg.output_dir)
    policy.save_pretrained(out)
    pre, post = make_tag_pi0_pre_post_processors(policy.config)
    pre.save_pretrained(out)
    post.save_pretrained(out)
    return out


@parser.wrap()
def convert_cli(cfg: ConvertConfig) -> None:
    out = convert(cfg)
    print(f"tag_pi0 checkpoint with tag_pi0 processors at {out}; train with lerobot-train --policy.path={out}")


def main() -> None:
    logging.basicConfig(level=logging.INFO)
    convert_cli()


if __name__ == "__main__":
    main()
