"""The attention tool's section of a results page: its summary, from the attention stage's run folders."""

from __future__ import annotations

from pathlib import Path

from ..reporting.page import PageContext, Section
from .recipes import results_section
from .runs import load_run, run_folders


class AttentionSummary(Section):
    """The summary of the attention page (``page``, beside the results page) from every run folder of the
    config's ``attention_dir``; nothing while the stage has measured no run."""

    def __init__(self, page: str):
        self.page = page

    def render(self, ctx: PageContext) -> list[str]:
        folder = ctx.config.get("attention_dir")
        folders = run_folders(Path(folder)) if folder else []
        return results_section([load_run(f, ctx.results_dir) for f in folders], self.page) if folders else []
