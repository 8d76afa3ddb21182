"""The TAG policy contract (lerobot_tag/guidance/adapter.py): docs/policy.md lists exactly its hooks, every TAG type
is LeRobot's own base constructor with the TAG model module in it (construction.py), a constructor that builds
anything else is refused by name, and every registry type resolves what its folder must hold."""

import re
import sys
import textwrap
import types
from pathlib import Path

import pytest
from torch import nn

from lerobot.policies.rtc.configuration_rtc import RTCConfig

from lerobot_tag import registry
from lerobot_tag.guidance import GuidedSamplerMixin, TAGPolicyMixin
from lerobot_tag.guidance.adapter import interface_hooks
from lerobot_tag.guidance.construction import base_model_class, building

from .helpers import KITS, PI0, SMOLVLA, make_config

DOC = Path(__file__).resolve().parents[2] / "docs" / "policy.md"
SECTION = "### A fourth flow-matching policy"
# What TAGPolicyMixin.__init__ sets besides the base constructor (documented in docs/policy.md).
TAG_ADDITIONS = {"_uncond_source", "_static_uncond_cache", "_resize_warned"}


# --- (a) the documented hooks are the interface's -------------------------------------------------------------
def documented_hooks(text: str) -> dict[str, list[str]]:
    """The section's hook names by group: a ``#### ... (`group`)`` heading, then one ``- `name...`` bullet each."""
    lines = text[text.index(SECTION) :].splitlines()[1:]
    end = next((i for i, line in enumerate(lines) if re.match(r"#{1,3} ", line)), len(lines))
    groups: dict[str, list[str]] = {}
    group = None
    for line in lines[:end]:
        if line.startswith("#### "):
            m = re.search(r"\(`(\w+)`\)\s*$", line)
            group = m.group(1) if m else None  # another heading (construction, the folder) ends the group
            if group is not None:
                assert group not in groups, f"group {group} listed twice"
                groups[group] = []
        elif group is not None and (m := re.match(r"- `([A-Za-z_]\w*)", line)):
            groups[group].append(m.group(1))
    return groups


def test_the_parser_reads_groups_and_bullets_and_stops_at_the_next_section():
    text = textwrap.dedent(
        """\
        ### A fourth flow-matching policy
        - `outside` (before any group)
        #### Model hooks (`model`)
        - `embed_images(images)`: one
          `continued` is not a bullet
        - `tag_denoise`: two
        #### The folder
        - `reference.py`: not a hook
        #### Base (`policy_base`)
        - `__init__(config)`: three
        ### Next section
        #### Stale (`model_base`)
        - `gone`
        """
    )
    assert documented_hooks(text) == {"model": ["embed_images", "tag_denoise"], "policy_base": ["__init__"]}


def test_the_documented_contract_lists_exactly_the_interface_hooks_group_by_group():
    documented = documented_hooks(DOC.read_text())
    hooks = interface_hooks()
    assert list(documented) == list(hooks)  # the five groups, in the interface's order
    for group, names in hooks.items():
        assert len(documented[group]) == len(set(documented[group])), f"{group}: a hook listed twice"
        assert sorted(documented[group]) == sorted(names), (
            f"{group}: documented but not in the interface {sorted(set(documented[group]) - set(names))}, "
            f"in the interface but undocumented {sorted(set(names) - set(documented[group]))}"
        )


# --- (b) a TAG policy is LeRobot's own constructor with the TAG model module ---------------------------------
def stand_in(model_cls: type[nn.Module]) -> type[nn.Module]:
    """A subclass of the base's model class that builds nothing (the base's own would build the full shapes)."""

    class StandIn(model_cls):
        def __init__(self, config, rtc_processor=None):
            nn.Module.__init__(self)
            self.config = config
            self.rtc_processor = rtc_processor

    return StandIn


def plain_twin(tag_type: registry.TAGType, config):
    """The LeRobot base policy, built by its own constructor on ``config``, its model class a stand-in."""
    base = tag_type.base_policy_cls
    with building(stand_in(base_model_class(tag_type.policy_cls.tag_model_class, base)), base):
        return base(config)


def attributes(policy) -> dict:
    """What a constructor leaves on the policy: each instance attribute's type, and the submodules' names."""
    return {
        "dict": {k: type(v) for k, v in vars(policy).items()},
        "modules": list(policy._modules),
        "rtc_processor": type(policy.rtc_processor),
        "config": type(policy.config),
    }


def without_tag_additions(attrs: dict) -> dict:
    return {**attrs, "dict": {k: v for k, v in attrs["dict"].items() if k not in TAG_ADDITIONS}}


@pytest.mark.parametrize("rtc", [False, True], ids=["no_rtc", "rtc"])
@pytest.mark.parametrize("name", list(registry.BUILTIN))
def test_a_tag_policy_is_what_lerobots_own_constructor_builds_plus_the_documented_additions(name, rtc):
    tag_type = registry.get(name)
    kit = KITS[name]
    overrides = {"rtc_config": RTCConfig(enabled=True)} if rtc else {}
    policy = tag_type.policy_cls(make_config(kit, **overrides))
    plain = plain_twin(tag_type, make_config(kit, **overrides))
    tag_attrs = attributes(policy)
    assert TAG_ADDITIONS <= set(tag_attrs["dict"])
    assert without_tag_additions(tag_attrs) == attributes(plain)
    assert type(policy.model) is tag_type.policy_cls.tag_model_class
    assert isinstance(policy.model, base_model_class(type(policy.model), tag_type.base_policy_cls))
    # LeRobot's constructor passes its RTC processor into the model it builds, for the TAG model too.
    assert policy.model.rtc_processor is policy.rtc_processor and plain.model.rtc_processor is plain.rtc_processor
    assert (policy.rtc_processor is None) == (not rtc)


def test_the_comparison_sees_a_skipped_or_an_added_construction_step(monkeypatch):
    """The attribute comparison above is sensitive: a TAG constructor that skipped LeRobot's reset, or did a step
    of its own, leaves other attributes than LeRobot's constructor does."""
    tag_type = registry.get(PI0.type)
    plain = attributes(plain_twin(tag_type, make_config(PI0)))

    class AddsAStep(tag_type.policy_cls):
        def __init__(self, config, **kwargs):
            super().__init__(config, **kwargs)
            self._extra = None

    assert without_tag_additions(attributes(AddsAStep(make_config(PI0)))) != plain
    monkeypatch.setattr(tag_type.base_policy_cls, "reset", lambda self: None)  # the constructor's reset() step
    skipped = without_tag_additions(attributes(tag_type.policy_cls(make_config(PI0))))
    assert "_queues" not in skipped["dict"] and skipped != plain


# --- (c) a constructor that does not build the TAG model is refused, and the name is always restored ---------
FAKE_LEROBOT_POLICY = '''
"""A LeRobot-like policy module: its constructor builds its model by the module-level name (as LeRobot 0.6's do),
or, with BY_NAME False, through a name bound at import (as a release that stopped doing so would)."""
from torch import nn
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot_tag.policies.tag_pi0.configuration_tag_pi0 import TAGPI0Config

BY_NAME = True
FAIL = False


class FakeModel(nn.Module):
    def __init__(self, config, rtc_processor=None):
        super().__init__()
        self.config = config
        self.rtc_processor = rtc_processor

    def sample_noise(self, shape, device):
        raise NotImplementedError

    def _rtc_enabled(self):
        return False


_BOUND_AT_IMPORT = FakeModel


class FakePolicy(PreTrainedPolicy):
    config_class = TAGPI0Config
    name = "fake"

    def __init__(self, config, **kwargs):
        super().__init__(config)
        self.rtc_processor = None
        self.model = (FakeModel if BY_NAME else _BOUND_AT_IMPORT)(config, rtc_processor=self.rtc_processor)
        if FAIL:
            raise ValueError("the base constructor failed")
        self.reset()

    def reset(self):
        pass

    def get_optim_params(self):
        return self.parameters()

    def forward(self, batch):
        raise NotImplementedError

    def predict_action_chunk(self, batch, **kwargs):
        raise NotImplementedError

    def select_action(self, batch, **kwargs):
        raise NotImplementedError
'''


@pytest.fixture
def fake():
    """The fake LeRobot module, its model class, and a TAG type over it whose model hooks do nothing."""
    module = types.ModuleType("fake_lerobot_policy")
    sys.modules[module.__name__] = module
    try:
        exec(compile(FAKE_LEROBOT_POLICY, module.__name__, "exec"), vars(module))

        class TAGFakeModel(GuidedSamplerMixin, module.FakeModel):
            def embed_images(self, images):
                return images

            def tag_prefix_cache(self, img_embs, img_masks, inputs):
                return None

            def tag_denoise(self, prefix, x_t, timestep):
                return x_t

            def tag_cond_prefix(self, prefix, bsize):
                return prefix

        class TAGFakePolicy(TAGPolicyMixin, module.FakePolicy):
            config_class = module.TAGPI0Config
            name = "tag_fake"
            tag_model_class = TAGFakeModel

        yield module, module.FakeModel, TAGFakePolicy
    finally:
        del sys.modules[module.__name__]


def test_a_base_constructor_that_builds_by_the_module_level_name_builds_the_tag_model(fake):
    module, model_cls, policy_cls = fake
    policy = policy_cls(make_config(PI0))
    assert type(policy.model) is policy_cls.tag_model_class
    assert module.FakeModel is model_cls  # restored
    assert type(module.FakePolicy(make_config(PI0)).model) is model_cls  # the plain base builds its own again


def test_a_base_constructor_that_builds_by_another_name_is_refused_and_the_name_restored(fake):
    module, model_cls, policy_cls = fake
    module.BY_NAME = False
    with pytest.raises(RuntimeError) as err:
        policy_cls(make_config(PI0))
    message = str(err.value)
    assert "FakePolicy.__init__ (lerobot " in message
    assert "built FakeModel as self.model, not TAGFakeModel" in message
    assert "no longer builds its model by the module-level name FakeModel" in message
    assert module.FakeModel is model_cls


def test_a_base_constructor_that_fails_leaves_the_name_restored(fake):
    module, model_cls, policy_cls = fake
    module.FAIL = True
    with pytest.raises(ValueError, match="the base constructor failed"):
        policy_cls(make_config(PI0))
    assert module.FakeModel is model_cls


def test_a_base_module_without_the_module_level_model_class_is_refused(fake):
    module, model_cls, policy_cls = fake
    del module.FakeModel
    with pytest.raises(TypeError, match="fake_lerobot_policy has no module-level FakeModel"):
        policy_cls(make_config(PI0))
    assert "FakeModel" not in vars(module)  # nothing bound in its place


def test_a_tag_policy_without_a_model_class_is_refused(fake):
    _, _, policy_cls = fake

    class NoModel(policy_cls):
        tag_model_class = None

    with pytest.raises(TypeError, match="NoModel names no tag_model_class"):
        NoModel(make_config(PI0))


def test_a_tag_model_class_that_the_base_module_does_not_build_is_refused():
    """tag_pi0's policy with SmolVLA's TAG model: it extends no model class of pi0's module."""
    tag_pi0 = registry.get(PI0.type).policy_cls

    class Mixed(tag_pi0):
        tag_model_class = registry.get(SMOLVLA.type).policy_cls.tag_model_class

    with pytest.raises(TypeError, match=r"TAGVLAFlowMatching extends no model class of lerobot\.policies\.pi0"):
        Mixed(make_config(PI0))


@pytest.mark.parametrize("name", list(registry.BUILTIN))
def test_after_building_a_tag_policy_lerobots_module_builds_its_own_model_again(name):
    tag_type = registry.get(name)
    base = tag_type.base_policy_cls
    model_cls = base_model_class(tag_type.policy_cls.tag_model_class, base)
    tag_type.policy_cls(make_config(KITS[name]))
    assert vars(sys.modules[base.__module__])[model_cls.__name__] is model_cls
    with pytest.raises(ZeroDivisionError), building(tag_type.policy_cls.tag_model_class, base):
        assert vars(sys.modules[base.__module__])[model_cls.__name__] is tag_type.policy_cls.tag_model_class
        1 / 0  # noqa: B018
    assert vars(sys.modules[base.__module__])[model_cls.__name__] is model_cls


# --- (d) the registry ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", registry.names())
def test_every_registry_type_resolves_its_folder(name):
    tag_type = registry.get(name)
    config_cls, policy_cls = tag_type.config_cls, tag_type.policy_cls
    assert config_cls.__name__.endswith("Config") and issubclass(policy_cls, TAGPolicyMixin)
    assert policy_cls.name == name and policy_cls.config_class is config_cls
    assert config_cls.__module__ == f"{tag_type.package}.configuration_{name}"
    assert policy_cls.__module__ == f"{tag_type.package}.modeling_{name}"
    make_processors = tag_type.make_processors
    assert callable(make_processors) and make_processors.__name__ == f"make_{name}_pre_post_processors"
    assert issubclass(config_cls, tag_type.base_config_cls) and issubclass(policy_cls, tag_type.base_policy_cls)
    ref = tag_type.reference
    assert ref.__name__ == f"{tag_type.package}.reference"
    assert all(callable(getattr(ref, f)) for f in ("two_pass_tag", "plain_chunk", "vision_tower"))


@pytest.mark.parametrize("name", list(registry.BUILTIN))
def test_every_builtin_type_has_a_convert_module(name):
    import importlib.util

    assert importlib.util.find_spec(registry.get(name).convert_module) is not None


def test_an_unknown_type_is_an_error_listing_the_known_ones():
    with pytest.raises(ValueError) as err:
        registry.get("nope")
    assert "'nope'" in str(err.value)
    assert str(list(registry.TAG_TYPES)) in str(err.value)
    assert set(registry.BUILTIN) <= set(registry.TAG_TYPES)
