"""The one way the results pages save a matplotlib figure (same layout and resolution for every plot)."""

from __future__ import annotations

from pathlib import Path


def save_figure(fig, path: Path) -> None:
    """Lay out, write to ``path`` (its folder made) and close ``fig``, so a long report does not keep figures."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
