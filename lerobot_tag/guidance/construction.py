"""A TAG policy is built by its LeRobot base policy's own constructor, with the TAG model module in it.

LeRobot 0.6's policy constructors hard-wire their model class (``PI0Policy.__init__`` ends with
``self.model = PI0Pytorch(config, rtc_processor=self.rtc_processor)``, SmolVLA's with
``VLAFlowMatching(...)``) and offer no factory method to override. Replaying that constructor step by
step would break silently when a LeRobot release changes it. Instead, for the duration of the base
constructor, the module-level name it builds by is bound to the TAG model class (a subclass of the
base's model class, with the same signature), so every other step (RTC processor, gradient
checkpointing, device, reset, and whatever a later release adds) is LeRobot's own. The rebinding is
undone when the constructor returns, under a lock, and a constructor that did not build the TAG class
is an error naming the LeRobot version, never a silent plain model.
"""

from __future__ import annotations

import contextlib
import sys
import threading
from collections.abc import Iterator

from torch import nn

_LOCK = threading.RLock()


def base_model_class(tag_model_class: type[nn.Module], base_policy: type) -> type[nn.Module]:
    """The LeRobot model class that ``tag_model_class`` extends and ``base_policy``'s module builds by name:
    the first class of its MRO defined in the base policy's own module."""
    module = base_policy.__module__
    for cls in tag_model_class.__mro__[1:]:
        if cls.__module__ == module:
            return cls
    raise TypeError(
        f"{tag_model_class.__name__} extends no model class of {module} (the module of {base_policy.__name__}); "
        "a TAG model module subclasses the model class its base policy builds."
    )


@contextlib.contextmanager
def building(tag_model_class: type[nn.Module], base_policy: type) -> Iterator[None]:
    """Inside the block, ``base_policy``'s module builds ``tag_model_class`` where it builds its own model."""
    base = base_model_class(tag_model_class, base_policy)
    namespace = vars(sys.modules[base_policy.__module__])
    if namespace.get(base.__name__) is not base:
        raise TypeError(f"{base_policy.__module__} has no module-level {base.__name__} to build {tag_model_class}.")
    with _LOCK:
        namespace[base.__name__] = tag_model_class
        try:
            yield
        finally:
            namespace[base.__name__] = base


def check_built(policy, tag_model_class: type[nn.Module], base_policy: type) -> None:
    """The base constructor built the TAG model module, or a clear error (a LeRobot that builds otherwise)."""
    model = getattr(policy, "model", None)
    if type(model) is not tag_model_class:
        import lerobot

        base = base_model_class(tag_model_class, base_policy)
        raise RuntimeError(
            f"{base_policy.__name__}.__init__ (lerobot {lerobot.__version__}) built {type(model).__name__} as "
            f"self.model, not {tag_model_class.__name__}: it no longer builds its model by the module-level name "
            f"{base.__name__}. lerobot_tag supports lerobot 0.6; see lerobot_tag/guidance/construction.py."
        )
