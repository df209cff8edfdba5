"""Matplotlib plumbing shared by the workflow figures: the headless (Agg) pyplot and the
one way a figure is written (figure-level text such as the title wrapped to the figure's width,
tight layout, saved, closed)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["pyplot", "save_figure"]


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (imported on first use: the CLI stays fast)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _wrap_to_figure(fig) -> None:
    """Break each horizontal figure-level text (the title of ``fig.suptitle``, ``fig.text``) that
    runs past the figure's sides at spaces onto as many lines as keep it inside: the layout makes
    room for such a text above or below the axes, not beside them, so an over-long title of a
    narrow figure would be clipped.  Texts that fit are left as they are."""
    renderer = fig.canvas.get_renderer()
    W = fig.bbox.width
    for text in fig.texts:
        if text.get_rotation() != 0 or not text.get_text():
            continue
        x = fig.transFigure.inverted().transform(text.get_transform().transform(text.get_position()))[0]
        ha = text.get_horizontalalignment()
        room = 0.98 * W * {"left": 1.0 - x, "right": x}.get(ha, 2.0 * min(x, 1.0 - x))
        if room <= 0 or text.get_window_extent(renderer).width <= room:
            continue
        lines = []
        for paragraph in text.get_text().split("\n"):
            line = ""
            for word in paragraph.split(" "):
                trial = f"{line} {word}" if line else word
                text.set_text(trial)
                if line and text.get_window_extent(renderer).width > room:
                    lines.append(line)
                    line = word
                else:
                    line = trial
            lines.append(line)
        text.set_text("\n".join(lines))


def save_figure(fig, path, dpi: int = 120) -> Path:
    """Lay out ``fig`` (an over-long title wrapped to the figure's width), write it to ``path``
    (PNG at ``dpi``) and close it.

    Args:
        fig: a matplotlib figure.
        path: output file.
        dpi: resolution, dots per inch.

    Returns:
        The path written.
    """
    path = Path(path)
    _wrap_to_figure(fig)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
    return path
