"""Every committed results page, and the README's what-holds block, is what the report makes of the committed
evaluation JSON today (regenerate with ``python -m lerobot_tag.experiment.report`` / the report stage)."""

import os
from pathlib import Path

import pytest
import yaml

from lerobot_tag.experiment.report import page_context, page_text, readme_block, update_readme

REPO = Path(__file__).resolve().parents[2]


def _has_cells(config_path: Path) -> bool:
    """Whether the recipe's results folder holds evaluated cells (a recipe not run yet has no page)."""
    return any((REPO / yaml.safe_load(config_path.read_text())["results_dir"]).glob("*/*/*.json"))


CONFIGS = sorted(p for p in (REPO / "experiments").glob("*/config.yaml") if _has_cells(p))


@pytest.mark.parametrize("config_path", CONFIGS, ids=[p.parent.name for p in CONFIGS])
def test_each_committed_page_regenerates_from_its_json(config_path, tmp_path, monkeypatch):
    monkeypatch.chdir(REPO)  # the configs name their folders relative to the repository
    config = yaml.safe_load(config_path.read_text())
    docs = Path(config["docs_path"])
    ctx = page_context(
        Path(config["results_dir"]), docs, Path(config["images_dir"]), config_path.relative_to(REPO), tmp_path
    )
    assert page_text(ctx) == docs.read_text(), (
        f"{docs} is stale: regenerate it (python -m lerobot_tag.experiment.report)"
    )
    assert page_text(ctx).startswith("# Results") and "\n## What holds\n" in page_text(ctx)
    if config.get("readme"):
        readme = Path(config["readme"])
        block = readme_block(ctx.data["verdicts"], os.path.relpath(docs, readme.parent))
        assert update_readme(readme, block) == readme.read_text(), "the README's what-holds block is stale"


def test_every_recipe_with_cells_has_its_page_checked():
    assert {p.parent.name for p in CONFIGS} >= {"tag_clutter_10k", "tag_clutter", "tag_clutter_10k_telea"}
