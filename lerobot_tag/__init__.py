"""lerobot-tag: Target-Agnostic Guidance (TAG) for LeRobot's flow-matching policies.

Importing this package registers, in LeRobot's registries:
- every TAG policy type of :mod:`.registry` (``tag_pi0``, ``tag_pi05``, ``tag_smolvla``: config,
  policy, processors) and their processor steps;
- the ``tag_clutter`` env type and its gymnasium ids.
"""

from . import (
    envs,  # noqa: F401  (registers the tag_clutter env config and gym ids)
    naming,  # noqa: F401
    registry,
)

registry.load_all()

__version__ = "0.1.0"
