"""A results page is a list of sections with one contract; a new question is a new section.

A :class:`Section` reads what it needs from the :class:`PageContext` (the config, the pooled cells, the
paths) and returns its markdown lines, empty when it has nothing to say. :func:`render_page` renders the
sections in order inside one p-value family (:mod:`.pvalues`), so that every exploratory p-value on the
page gets its Benjamini-Hochberg q-value over that page.
"""

from __future__ import annotations

import abc
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .pvalues import collecting


@dataclass
class PageContext:
    """What the sections of one page read. ``cells`` are the raw cell JSON of the page's results folder (the
    main plan's, seeds matched), ``stats`` those cells pooled, ``sweep`` the schedule sweep's cells; ``data``
    holds what a page's builder computed once for several sections (e.g. the verdicts)."""

    results_dir: Path
    config: dict[str, Any] = field(default_factory=dict)
    config_path: Path | None = None
    config_text: str | None = None
    docs_path: Path | None = None
    images_dir: Path | None = None
    cells: list[dict] = field(default_factory=list)
    stats: list = field(default_factory=list)
    sweep: list[dict] = field(default_factory=list)
    left_out: list[dict] = field(default_factory=list)
    policy_type: str = "tag_pi0"
    data: dict[str, Any] = field(default_factory=dict)

    def link(self, path: Path) -> str:
        """``path`` relative to the page (for an image or another page)."""
        return os.path.relpath(path, self.docs_path.parent) if self.docs_path else str(path)

    def folders(self, key: str) -> dict[str, Path]:
        """A config mapping of names to results folders (``arms``, ``bases``)."""
        return {k: Path(v) for k, v in (self.config.get(key) or {}).items()}


class Section(abc.ABC):
    """One part of a page."""

    @abc.abstractmethod
    def render(self, ctx: PageContext) -> list[str]:
        """The section's markdown lines (each a line of the page), or none."""


def render_page(sections: list[Section], ctx: PageContext) -> str:
    with collecting() as family:
        lines = [line for section in sections for line in section.render(ctx)]
    return family.finish("\n".join(lines) + "\n")
