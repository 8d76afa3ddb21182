"""The one list of TAG policy types: the package's registration, the experiment, benchmarks, attention
and tests all read it.

A type is its folder (``configuration_<type>.py``, ``modeling_<type>.py``, ``processor_<type>.py``,
``reference.py``, ``convert.py``, as LeRobot's factory expects them) and one line in :data:`BUILTIN`.
Everything else is found from the folder by LeRobot's own naming convention, lazily, so that reading
the list imports no model code. A plugin of a plugin (or a test) adds a type with :func:`register`.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from functools import cached_property
from types import ModuleType

# name -> the package of its folder
BUILTIN: dict[str, str] = {
    "tag_pi0": "lerobot_tag.policies.tag_pi0",
    "tag_pi05": "lerobot_tag.policies.tag_pi05",
    "tag_smolvla": "lerobot_tag.policies.tag_smolvla",
}


@dataclass(frozen=True)
class TAGType:
    """One TAG policy type, resolved from its folder on first use."""

    name: str
    package: str

    def _module(self, stem: str) -> ModuleType:
        return importlib.import_module(f"{self.package}.{stem}")

    def load(self) -> ModuleType:
        """Import the folder's package, which registers the config type and processor steps with LeRobot."""
        return importlib.import_module(self.package)

    @cached_property
    def config_cls(self) -> type:
        self.load()
        from lerobot.configs import PreTrainedConfig

        return PreTrainedConfig.get_choice_class(self.name)

    @cached_property
    def policy_cls(self) -> type:
        """Found as LeRobot's factory finds it (``modeling_<type>``, ``<Config minus "Config">Policy``)."""
        self.load()
        from lerobot.policies.factory import get_policy_class

        return get_policy_class(self.name)

    @cached_property
    def make_processors(self):
        return getattr(self._module(f"processor_{self.name}"), f"make_{self.name}_pre_post_processors")

    @property
    def base_config_cls(self) -> type:
        return self.config_cls.tag_base_config

    @property
    def base_type(self) -> str:
        return self.config_cls.tag_base_type

    @property
    def base_policy_cls(self) -> type:
        return self.policy_cls.tag_base_policy()

    @property
    def reference(self) -> ModuleType:
        """``reference.py``: the two-pass TAG and the base's plain chunk, written with the base's own methods."""
        return self._module("reference")

    @property
    def convert_module(self) -> str:
        return f"{self.package}.convert"


TAG_TYPES: dict[str, TAGType] = {name: TAGType(name, package) for name, package in BUILTIN.items()}


def names() -> tuple[str, ...]:
    return tuple(TAG_TYPES)


def get(name: str) -> TAGType:
    """The type named ``name``, or an error listing the known ones."""
    try:
        return TAG_TYPES[name]
    except KeyError:
        raise ValueError(f"unknown TAG policy type {name!r}; known: {list(TAG_TYPES)}") from None


def register(name: str, package: str) -> TAGType:
    """Add a type (its folder's package) to the list, e.g. from another plugin or a test."""
    if name in TAG_TYPES and TAG_TYPES[name].package != package:
        raise ValueError(f"TAG policy type {name!r} is already registered from {TAG_TYPES[name].package}.")
    TAG_TYPES[name] = TAGType(name, package)
    return TAG_TYPES[name]


def load_all() -> None:
    """Import every type's package (LeRobot's registries then know their configs and processor steps)."""
    for tag_type in TAG_TYPES.values():
        tag_type.load()
