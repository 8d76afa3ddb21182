"""The tag_pi05 policy: LeRobot's pi0.5 with Target-Agnostic Guidance.

Importing this package registers the ``tag_pi05`` config type; the factory finds ``TAGPI05Policy``
and ``make_tag_pi05_pre_post_processors`` by LeRobot's naming convention.
"""

from .configuration_tag_pi05 import TAGPI05Config
from .processor_tag_pi05 import make_tag_pi05_pre_post_processors

__all__ = ["TAGPI05Config", "make_tag_pi05_pre_post_processors"]
