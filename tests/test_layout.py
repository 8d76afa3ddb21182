"""The package's layering: the shared dataset I/O sits below the parts that use it, so none imports another."""

import ast
from pathlib import Path

import pytest

import lerobot_tag

PACKAGE = Path(lerobot_tag.__file__).parent


def _imported_subpackages(package: str) -> set[str]:
    """The ``lerobot_tag`` subpackages that modules of ``package`` import (absolute or relative)."""
    found = set()
    for path in (PACKAGE / package).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level == 0 and (node.module or "").startswith("lerobot_tag."):
                    found.add(node.module.split(".")[1])
                elif node.level == 2 and node.module:  # from ..<sub> import ...
                    found.add(node.module.split(".")[0])
            elif isinstance(node, ast.Import):
                found |= {a.name.split(".")[1] for a in node.names if a.name.startswith("lerobot_tag.")}
    return found - {package}


@pytest.mark.parametrize(
    ("package", "forbidden"),
    [
        ("counterfactual", {"synthesis", "envs", "experiment"}),
        ("synthesis", {"counterfactual", "envs", "experiment"}),
        ("datasets", {"counterfactual", "synthesis", "envs", "experiment", "policies", "guidance"}),
    ],
)
def test_no_cross_imports(package, forbidden):
    assert not _imported_subpackages(package) & forbidden


def test_the_dataset_io_is_used_from_its_one_home():
    assert {"datasets"} <= _imported_subpackages("counterfactual")
    assert {"datasets"} <= _imported_subpackages("synthesis")
