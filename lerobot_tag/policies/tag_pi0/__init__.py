"""The tag_pi0 policy: LeRobot's pi0 with Target-Agnostic Guidance.

Importing this package registers the ``tag_pi0`` config type and its processor steps; the factory
finds ``TAGPI0Policy`` and ``make_tag_pi0_pre_post_processors`` by LeRobot's naming convention.
"""

from .configuration_tag_pi0 import TAGPI0Config, UncondMode
from .processor_tag_pi0 import make_tag_pi0_pre_post_processors

__all__ = ["TAGPI0Config", "UncondMode", "make_tag_pi0_pre_post_processors"]
