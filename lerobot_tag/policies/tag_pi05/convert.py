"""A pi05 checkpoint as a tag_pi05 checkpoint, with tag_pi05's processors, for fine-tuning.

    python -m lerobot_tag.policies.tag_pi05.convert --pretrained_path=lerobot/pi05_base \
        --output_dir=checkpoints/tag_pi05_base
    lerobot-train --policy.path=checkpoints/tag_pi05_base --dataset.repo_id=... --policy.counterfactual_prob=0.1

Why: see :mod:`lerobot_tag.policies.common.convert`.
"""

from ..common.convert import ConvertConfig, convert_commands
from .modeling_tag_pi05 import TAGPI05Policy
from .processor_tag_pi05 import make_tag_pi05_pre_post_processors

__all__ = ["ConvertConfig", "convert", "main"]

# convert(cfg, config=None): ``config`` replaces the checkpoint's (e.g. a small model size, which a
# pi05 config cannot name).
convert, main = convert_commands(TAGPI05Policy, make_tag_pi05_pre_post_processors)

if __name__ == "__main__":
    main()
