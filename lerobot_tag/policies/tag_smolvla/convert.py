"""A SmolVLA checkpoint as a tag_smolvla checkpoint, with tag_smolvla's processors, for fine-tuning.

    python -m lerobot_tag.policies.tag_smolvla.convert --pretrained_path=lerobot/smolvla_base \
        --output_dir=checkpoints/tag_smolvla_base
    lerobot-train --policy.path=checkpoints/tag_smolvla_base --dataset.repo_id=... --policy.counterfactual_prob=0.1

Why: see :mod:`lerobot_tag.policies.common.convert`.
"""

from ..common.convert import ConvertConfig, convert_commands
from .modeling_tag_smolvla import TAGSmolVLAPolicy
from .processor_tag_smolvla import make_tag_smolvla_pre_post_processors

__all__ = ["ConvertConfig", "convert", "main"]

# convert(cfg, config=None): ``config`` replaces the checkpoint's (e.g. a small model size, which a
# smolvla config cannot name).
convert, main = convert_commands(TAGSmolVLAPolicy, make_tag_smolvla_pre_post_processors)

if __name__ == "__main__":
    main()
