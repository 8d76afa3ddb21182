"""The one way the results pages save a matplotlib figure (same layout and resolution for every plot)."""

from __future__ import annotations

from pathlib import Path


def save_figure(fig, path: Path, dpi: int = 110) -> None:
    """Lay out, write to ``path`` (its folder made) and close ``fig``, so a long report does not keep figures.
    The attention figures pass a higher ``dpi``: their panels are images read pixel by pixel."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
