"""``kit``: run a test once per TAG policy type; tests marked ``contract`` also run on ``tag_toy``.

``tag_toy`` (tests/policy/toy/) is a fourth TAG type written against the adapter interface only;
the contract tests (guided inference, caches, select_action, save/load) prove that a type which
implements only that interface gets all of TAG.
"""

from lerobot_tag import registry

from .helpers import ALL_KITS, KITS, Kit

ALL_KITS["tag_toy"] = Kit.of(registry.register("tag_toy", "policy.toy"))


def _names(argnames) -> list[str]:
    return [n.strip() for n in argnames.split(",")] if isinstance(argnames, str) else list(argnames)


def pytest_generate_tests(metafunc):
    if "kit" not in metafunc.fixturenames:
        return
    if any("kit" in _names(m.args[0]) for m in metafunc.definition.iter_markers("parametrize")):
        return  # the test names its own kits
    kits = ALL_KITS if metafunc.definition.get_closest_marker("contract") else KITS
    metafunc.parametrize("kit", list(kits.values()), ids=list(kits))
