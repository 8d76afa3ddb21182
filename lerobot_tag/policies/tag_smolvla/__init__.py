"""The tag_smolvla policy: LeRobot's SmolVLA with Target-Agnostic Guidance.

Importing this package registers the ``tag_smolvla`` config type and its small model's word
tokenizer; the factory finds ``TAGSmolVLAPolicy`` and ``make_tag_smolvla_pre_post_processors`` by
LeRobot's naming convention.
"""

from .configuration_tag_smolvla import TAGSmolVLAConfig, UncondMode
from .processor_tag_smolvla import make_tag_smolvla_pre_post_processors

__all__ = ["TAGSmolVLAConfig", "UncondMode", "make_tag_smolvla_pre_post_processors"]
