"""The package's layering: the shared dataset I/O sits below the parts that use it, so none imports another."""

import ast
from pathlib import Path

import pytest

import lerobot_tag

PACKAGE = Path(lerobot_tag.__file__).parent


def _imported_subpackages(package: str) -> set[str]:
    """The ``lerobot_tag`` subpackages that modules of ``package`` import: absolute imports and relative ones of
    every depth, resolved against each module's own place (``from ...reporting import x`` in
    ``envs/libero/replay_cli.py`` is ``reporting``), in functions too."""
    found = set()
    for path in (PACKAGE / package).rglob("*.py"):
        parts = path.relative_to(PACKAGE).with_suffix("").parts  # e.g. ("envs", "libero", "replay_cli")
        here = list(parts[:-1])  # the package a relative import starts from (a module's, or an __init__'s own)
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level == 0:
                    module = node.module or ""
                    if module.startswith("lerobot_tag."):
                        found.add(module.split(".")[1])
                    continue
                base = here[: len(here) - (node.level - 1)] if node.level > 1 else here
                target = [*base, *(node.module.split(".") if node.module else [])]
                if target:
                    found.add(target[0])
                else:  # from .. import x (at the package root): x are subpackages
                    found |= {a.name for a in node.names}
            elif isinstance(node, ast.Import):
                found |= {a.name.split(".")[1] for a in node.names if a.name.startswith("lerobot_tag.")}
    return found - {package}


@pytest.mark.parametrize(
    ("package", "forbidden"),
    [
        ("counterfactual", {"synthesis", "envs", "experiment"}),
        ("synthesis", {"counterfactual", "envs", "experiment"}),
        ("datasets", {"counterfactual", "synthesis", "envs", "experiment", "policies", "guidance"}),
        # the reporting layer is below the experiment and the attention tool, which build their pages on it
        ("reporting", {"experiment", "attention", "policies", "guidance", "synthesis", "counterfactual"}),
        ("attention", {"experiment"}),
        ("envs", {"experiment", "attention"}),
        ("guidance", {"experiment", "attention", "reporting", "envs"}),
        ("policies", {"experiment", "attention", "reporting"}),
        # the grounding pretraining sits below the experiment, whose pretrain stage runs it
        ("pretraining", {"experiment"}),
    ],
)
def test_no_cross_imports(package, forbidden):
    assert not _imported_subpackages(package) & forbidden


def test_the_dataset_io_is_used_from_its_one_home():
    assert {"datasets"} <= _imported_subpackages("counterfactual")
    assert {"datasets"} <= _imported_subpackages("synthesis")


def test_relative_imports_of_every_depth_are_resolved():
    # envs/libero/replay_cli.py reaches the reporting layer three dots up; the check must see it
    assert "reporting" in _imported_subpackages("envs")
    assert "guidance" in _imported_subpackages("attention")
