"""Matplotlib plumbing shared by the workflow figures: the headless (Agg) pyplot and the
one way a figure is written (tight layout, saved, closed)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["pyplot", "save_figure"]


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (imported on first use: the CLI stays fast)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path, dpi: int = 120) -> Path:
    """Lay out ``fig``, write it to ``path`` (PNG at ``dpi``) and close it.

    Args:
        fig: a matplotlib figure.
        path: output file.
        dpi: resolution, dots per inch.

    Returns:
        The path written.
    """
    path = Path(path)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
    return path
