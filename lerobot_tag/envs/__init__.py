"""Built-in MuJoCo clutter envs (``--env.type=tag_clutter``).

Importing this package registers the LeRobot ``EnvConfig`` and one gymnasium id per task
(``tag_clutter/<task>``) by entry-point string, so nothing heavy is imported until an env is made.
"""

from gymnasium.envs.registration import register, registry

from .configs import GYM_NAMESPACE, TagClutterEnvConfig, gym_id
from .libero import TagLiberoEnvConfig  # noqa: F401  (registers --env.type=tag_libero; imports no LIBERO)
from .tasks import INSTRUCTION_WORDS, TASKS

ENTRY_POINT = "lerobot_tag.envs.env:TagClutterEnv"

for _task in TASKS:
    if gym_id(_task) not in registry:
        register(id=gym_id(_task), entry_point=ENTRY_POINT, kwargs={"task": _task}, disable_env_checker=True)

__all__ = ["GYM_NAMESPACE", "INSTRUCTION_WORDS", "TASKS", "TagClutterEnvConfig", "gym_id"]
