"""Every exploratory p-value of a page gets its Benjamini-Hochberg q-value beside it.

A section formats a p-value with :func:`pval`; while a page renders (:func:`collecting`), that returns a
placeholder and records the value, and the page's text gets ``<p> (q <q>)`` once every section has
rendered, the family being every exploratory p-value on the page. Outside a page (a section rendered
alone) :func:`pval` is the plain number. The primary claims are a family of their own (Holm), not in here.
"""

from __future__ import annotations

import contextlib
import re
from collections.abc import Iterator
from contextvars import ContextVar

from .stats import benjamini_hochberg

_TOKEN = "\x00p{}\x00"
_FIND = re.compile("\x00p(\\d+)\x00")
_collector: ContextVar[list[tuple[float, str, float | None]] | None] = ContextVar("pvalues", default=None)


def _fmt(p: float, spec: str, floor: float | None) -> str:
    if floor is not None and p < floor:
        return "< " + f"{floor:.0e}".replace("e-0", "e-")  # 1e-4, as the pages have always written it
    return format(p, spec)


def pval(p: float, spec: str = ".2g", floor: float | None = None) -> str:
    """``p`` formatted with ``spec`` (``< floor`` below ``floor``); inside :func:`collecting`, also its q-value
    once the page is done."""
    values = _collector.get()
    if values is None:
        return _fmt(p, spec, floor)
    values.append((float(p), spec, floor))
    return _TOKEN.format(len(values) - 1)


class Family:
    """The p-values collected while a page renders; :meth:`finish` writes them out with their q-values."""

    def __init__(self) -> None:
        self.values: list[tuple[float, str, float | None]] = []

    def finish(self, text: str) -> str:
        qs = benjamini_hochberg([p for p, _, _ in self.values])

        def one(match: re.Match) -> str:
            i = int(match.group(1))
            p, spec, floor = self.values[i]
            return f"{_fmt(p, spec, floor)} (q {_fmt(qs[i], '.2g', floor)})"

        return _FIND.sub(one, text)


@contextlib.contextmanager
def collecting() -> Iterator[Family]:
    """Collect the p-values of the sections rendered inside the block into one family."""
    family = Family()
    token = _collector.set(family.values)
    try:
        yield family
    finally:
        _collector.reset(token)
