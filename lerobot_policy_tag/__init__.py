"""Plugin entry point: LeRobot imports installed ``lerobot_policy_*`` distributions by name.

Importing this module imports :mod:`lerobot_tag`, which registers the ``tag_pi0``, ``tag_pi05`` and
``tag_smolvla`` policies, their processor steps and the built-in envs with LeRobot.
"""

import lerobot_tag  # noqa: F401
