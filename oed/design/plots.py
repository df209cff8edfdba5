"""Figures of the designer: the along-track measurement pseudoinverse (seed 001, Figs. 1-5)
and the information-gain function over time.

Their text is plain Unicode (superscripts, the partial sign), not mathtext, and the log axis's
tick labels are the same labels written in Unicode (:class:`_UnicodeLogFormatter`): parsing
mathtext took ~0.4 s of the ~1 s the demo spent on its figures.  The demo's two figures have
fixed margins, not a tight layout (one draw less)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import LogFormatterSciNotation  # noqa: E402

from oed.design.information import measurement_pseudoinverse  # noqa: E402

__all__ = ["plot_pseudoinverse", "plot_information_gain", "plot_schedule"]

_COLORS = plt.rcParams["axes.prop_cycle"].by_key()["color"]


_SUPERSCRIPT = str.maketrans("0123456789-+", "\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079\u207b\u207a")


class _UnicodeLogFormatter(LogFormatterSciNotation):
    """matplotlib's log-axis labels (the same ticks labelled, ``2x10^-5``) in Unicode text:
    ``2×10⁻⁵`` instead of the mathtext ``$\\mathdefault{2\\times10^{-5}}$``."""

    def __call__(self, x, pos=None):
        label = super().__call__(x, pos)
        if not label.startswith("$"):
            return label
        body = label.strip("$").replace("\\mathdefault{", "", 1)
        body = body[:-1] if body.endswith("}") else body
        body = body.replace("\\times", "\u00d7").replace("\\cdot", "\u00b7")
        head, sep, exponent = body.partition("^")
        head = head.replace("-", "\u2212")
        return head + exponent.strip("{}").translate(_SUPERSCRIPT) if sep else head


def _save(fig, path, margins: dict | None = None) -> Path:
    """Write ``fig`` with fixed ``margins`` (``fig.subplots_adjust`` keywords: a tight layout
    costs one more draw), or a tight layout without them, and close it."""
    if margins is None:
        fig.tight_layout()
    else:
        fig.subplots_adjust(**margins)
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _shade_segments(ax, segments_s, label: bool = False):
    for k, (a, b) in enumerate(np.asarray(segments_s)):
        ax.axvspan(a / 3600, b / 3600, color=_COLORS[(k + 1) % len(_COLORS)], alpha=0.12, lw=0,
                   label=f"a{k + 1} thrust on" if label else None)


def plot_pseudoinverse(path, problem, schedules: dict, segments_s=None, title: str = "") -> Path:
    """Along-track elements of H^+ (seed 001, Eq. 10) for drag and each segment, one panel
    per schedule (e.g. ``{"constant": tau_u, "optimised": tau_o}``); markers at the
    measurement times, shading where each acceleration is active."""
    seg_default = problem.segments_s if segments_s is None else segments_s
    fig, axes = plt.subplots(len(schedules), 1, figsize=(8, 3.2 * len(schedules)), sharex=True, squeeze=False)
    rows = problem.acceleration_index
    for ax, (label, item) in zip(axes[:, 0], schedules.items()):
        tau, seg = (item if isinstance(item, tuple) else (item, seg_default))
        tau = np.asarray(tau)
        Hp = measurement_pseudoinverse(problem.H(tau, seg))
        m = tau.size
        for c, i in enumerate(rows):
            ax.plot(tau / 3600, Hp[i, m:] * 1e3, "-o", ms=3, lw=1, color=_COLORS[c % len(_COLORS)],
                    label=problem.names[i])
        _shade_segments(ax, seg)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_ylabel("along-track H\u207a [(um/s\u00b2)/km]")
        ax.set_title(f"{label} schedule" + (f" - {title}" if title else ""), fontsize=10)
        ax.legend(fontsize=8, ncol=len(rows))
    axes[-1, 0].set_xlabel("time [h]")
    n = len(schedules)
    return _save(fig, path, {"left": 0.09, "right": 0.98, "bottom": 0.55 / (3.2 * n), "top": 1 - 0.32 / (3.2 * n),
                             "hspace": 0.5 / 3.2})


def plot_information_gain(path, t_s, gain, tau_s, segments_s, criterion: str, parameters=(), title: str = "") -> Path:
    """Information-gain function (decrease of the criterion per unit measurement weight)
    over time with the optimised measurement times marked.

    Args:
        path: output image.
        t_s: ``(n,)`` times, s; gain: ``(n,)`` the gain there (criterion units per measurement).
        tau_s: the optimised measurement times, s; segments_s: ``(k, 2)`` thrust-on intervals, s.
        criterion: ``"A"``, ``"D"`` or ``"variance"``; parameters: the names it covers.
        title: the scenario's name for the title.
    """
    from oed.parameters import parameter_unit

    units = {parameter_unit(p) for p in parameters}
    unit = ("nats (log det)" if criterion == "D" else
            f"({units.pop()})\u00b2" if len(units) == 1 else "units of the criterion")
    fig, ax = plt.subplots(figsize=(8, 3.6))
    ax.plot(np.asarray(t_s) / 3600, gain, lw=1.2, label="information gain \u2212\u2202J/\u2202w(t)")
    g_at = np.interp(tau_s, t_s, gain)
    ax.plot(np.asarray(tau_s) / 3600, g_at, "v", ms=5, color="C3", label="optimised measurement times")
    _shade_segments(ax, segments_s, label=True)
    ax.set_xlabel("time since the epoch [h]")
    what = f"{criterion}({', '.join(parameters)})" if parameters else criterion
    ax.set_ylabel(f"decrease of {what}\nper measurement [{unit}]", fontsize=9)
    ax.set_yscale("log")
    ax.yaxis.set_major_formatter(_UnicodeLogFormatter())
    ax.yaxis.set_minor_formatter(_UnicodeLogFormatter(labelOnlyBase=False))
    ax.set_title(("" if not title else f"{title}: ") + f"where one more measurement lowers {what} most\n"
                 "(at an optimum the measurements sit on the peaks)", fontsize=9)
    ax.legend(fontsize=8)
    return _save(fig, path, {"left": 0.125, "right": 0.98, "bottom": 0.13, "top": 0.86})


def plot_schedule(path, result: dict, title: str = "") -> Path:
    """The uniform and the optimised measurement times over the thrust segments, with each
    parameter's predicted 1-sigma (a ``result.json`` of ``schedule``)."""
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(8, 4.8), gridspec_kw={"height_ratios": [1.2, 1]})
    rows = {"uniform": (result["uniform_times_s"], result["segments_h_initial"]),
            "optimised": (result["measurement_times_s"], result["segments_h"])}
    for y, (label, (tau, seg)) in enumerate(rows.items()):
        for k, (a, b) in enumerate(np.asarray(seg)):
            ax.fill_between([a, b], y - 0.4, y + 0.4, color=_COLORS[(k + 1) % len(_COLORS)], alpha=0.2, lw=0)
        ax.plot(np.asarray(tau) / 3600, np.full(len(tau), y), "|", ms=14, color="k")
    ax.set_yticks([0, 1], list(rows))
    ax.set_xlabel("time since epoch (h); shaded: thrust on")
    ax.set_title(title + (f"\n{result['message']}" if result.get("message") else ""), fontsize=9)
    acc = [p for p in result["parameters"] if result["units"][p] == "um/s^2"]
    x = np.arange(len(acc))
    bx.bar(x - 0.2, [result["sigma_uniform"][p] for p in acc], 0.4, label="uniform")
    bx.bar(x + 0.2, [result["sigma_optimized"][p] for p in acc], 0.4, label="optimised")
    bx.set_xticks(x, acc)
    bx.set_ylabel("predicted 1-sigma (um/s^2)")
    bx.legend(fontsize=8)
    return _save(fig, path)  # not on the demo's path; its title may take two lines
