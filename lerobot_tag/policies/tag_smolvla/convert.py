"""A SmolVLA checkpoint as a tag_smolvla checkpoint, with tag_smolvla's processors, for fine-tuning.

    python -m lerobot_tag.policies.tag_smolvla.convert --pretrained_path=lerobot/smolvla_base \
        --output_dir=checkpoints/tag_smolvla_base
    lerobot-train --policy.path=checkpoints/tag_smolvla_base --dataset.repo_id=... --policy.counterfactual_prob=0.1

Why: see :mod:`lerobot_tag.policies.common.convert`.
"""

from pathlib import Path

from ..common.convert import ConvertConfig, convert_checkpoint, make_cli
from .configuration_tag_smolvla import TAGSmolVLAConfig
from .modeling_tag_smolvla import TAGSmolVLAPolicy
from .processor_tag_smolvla import make_tag_smolvla_pre_post_processors

__all__ = ["ConvertConfig", "convert", "main"]


def convert(cfg: ConvertConfig, config: TAGSmolVLAConfig | None = None) -> Path:
    """``config`` replaces the checkpoint's (e.g. a small model size, which a smolvla config cannot name)."""
    return convert_checkpoint(cfg, TAGSmolVLAPolicy, make_tag_smolvla_pre_post_processors, config=config)


main = make_cli(convert, "tag_smolvla")

if __name__ == "__main__":
    main()
