"""lerobot-tag: Target-Agnostic Guidance (TAG) for LeRobot's flow-matching policies.

Importing this package registers, in LeRobot's registries:
- the ``tag_pi0``, ``tag_pi05`` and ``tag_smolvla`` policy types (config, policy, processors) and
  their processor steps;
- the ``tag_clutter`` env type and its gymnasium ids.
"""

from . import (
    envs,  # noqa: F401  (registers the tag_clutter env config and gym ids)
    naming,  # noqa: F401
)
from .policies import (
    tag_pi0,  # noqa: F401  (registers the policy and its processor steps)
    tag_pi05,  # noqa: F401
    tag_smolvla,  # noqa: F401
)

__version__ = "0.1.0"
