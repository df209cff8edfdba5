"""Posterior figures of ``thrust-oed infer`` (matplotlib, Agg backend).

* :func:`plot_marginals` -- marginal histograms of every parameter with a Gaussian fit
  (dash-dot, as seed 000 Figs. 6-7) and the true value when known;
* :func:`plot_thrust_drag` -- posterior members' thrust versus drag (seed 000 Fig. 8);
* :func:`plot_residuals` -- measurements minus the posterior-mean trajectory in the
  radial / along-track / cross-track (RSW) frame, with the +/-1 sigma noise band.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from inference.workflows.figures import pyplot, save_figure
from oed.parameters import is_thrust, parameter_group, parameter_unit

__all__ = ["plot_marginals", "plot_thrust_drag", "plot_residuals", "write_figures"]


def _label(name: str) -> str:
    return f"{name} [{parameter_unit(name)}]"


def plot_marginals(posterior, path: str | Path, truth: dict | None = None, bins: int = 40) -> Path:
    """Histogram of each parameter's posterior marginal with its Gaussian fit.

    Args:
        posterior: :class:`inference.estimation.posterior.Posterior`.
        path: output image.
        truth: optional ``{name: true value}`` drawn as a vertical line.
    """
    plt = pyplot()
    names = posterior.parameters
    E = posterior.ensemble
    p = len(names)
    ncol = min(4, p)
    nrow = math.ceil(p / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.4 * ncol, 2.8 * nrow), squeeze=False)
    for k, name in enumerate(names):
        ax = axes[k // ncol][k % ncol]
        x = E[:, k]
        mu, sd = float(x.mean()), float(x.std(ddof=1))
        # positions: plot offsets from the mean so the axis stays readable
        offset = mu if parameter_group(name) in ("position", "velocity") else 0.0
        ax.hist(x - offset, bins=bins, density=True, color="0.75", edgecolor="0.45", linewidth=0.4)
        if sd > 0:
            g = np.linspace(mu - 4 * sd, mu + 4 * sd, 200)
            ax.plot(g - offset, np.exp(-0.5 * ((g - mu) / sd) ** 2) / (sd * math.sqrt(2 * math.pi)), "k-.", lw=1.0)
        if truth and name in truth and truth[name] is not None:
            ax.axvline(float(truth[name]) - offset, color="C3", lw=1.2, label="truth")
        ax.set_xlabel(_label(name) + (" - mean" if offset else ""))
        ax.set_title(f"{mu:.6g} +/- {sd:.3g}" if not offset else f"sigma {sd:.3g}", fontsize=9)
        ax.set_yticks([])
    for k in range(p, nrow * ncol):
        axes[k // ncol][k % ncol].axis("off")
    fig.suptitle(f"Posterior marginals, {posterior.scenario_name} (N = {posterior.ensemble.shape[0]})", fontsize=10)
    return save_figure(fig, path)


def plot_thrust_drag(posterior, path: str | Path, truth: dict | None = None, max_points: int = 5000) -> Path:
    """Scatter of each thrust segment's acceleration against drag (seed 000 Fig. 8)."""
    plt = pyplot()
    names = posterior.parameters
    thrust = [n for n in names if is_thrust(n)]
    fig, axes = plt.subplots(1, max(1, len(thrust)), figsize=(4.2 * max(1, len(thrust)), 3.8), squeeze=False)
    E = posterior.ensemble[:max_points]
    for k, a in enumerate(thrust):
        ax = axes[0][k]
        if "drag" in names:
            xi = names.index("drag")
            ax.plot(E[:, xi], E[:, names.index(a)], ".", ms=2, alpha=0.5, color="C0")
            ax.set_xlabel(_label("drag"))
            rho = posterior.summary.correlation[xi, names.index(a)]
            ax.set_title(f"correlation {rho:+.2f}", fontsize=9)
            if truth and truth.get("drag") is not None and truth.get(a) is not None:
                ax.plot([truth["drag"]], [truth[a]], "r*", ms=10, label="truth")
                ax.legend(fontsize=8)
        else:
            ax.hist(E[:, names.index(a)], bins=40, color="0.7")
            ax.set_xlabel("(drag not estimated)")
        ax.set_ylabel(_label(a))
    if not thrust:
        axes[0][0].text(0.5, 0.5, "no thrust segments", ha="center", transform=axes[0][0].transAxes)
    return save_figure(fig, path)


def plot_residuals(times_s, residual_rsw_m, path: str | Path, sigma_m: float | None = None,
                   segments_s=None, title: str = "") -> Path:
    """Measured minus posterior-mean positions in RSW (radial, along-track, cross-track).

    Args:
        times_s: ``(m,)`` measurement times, s.
        residual_rsw_m: ``(m, 3)`` residuals, m.
        sigma_m: measurement 1-sigma per axis, m (drawn as a band).
        segments_s: ``(k, 2)`` thrust-on intervals, s (shaded).
    """
    plt = pyplot()
    t_h = np.asarray(times_s, dtype=float) / 3600.0
    res = np.asarray(residual_rsw_m, dtype=float)
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 6.5), sharex=True)
    for k, lab in enumerate(("radial", "along-track", "cross-track")):
        ax = axes[k]
        if segments_s is not None:
            for a, b in np.asarray(segments_s, dtype=float).reshape(-1, 2):
                ax.axvspan(a / 3600.0, b / 3600.0, color="C1", alpha=0.08)
        if sigma_m:
            ax.axhspan(-sigma_m, sigma_m, color="0.85", zorder=0)
        ax.axhline(0.0, color="0.4", lw=0.6)
        ax.plot(t_h, res[:, k], "o-", ms=3, lw=0.7, color="C0")
        rms = float(np.sqrt(np.mean(res[:, k] ** 2)))
        ax.set_ylabel(f"{lab} [m]")
        ax.set_title(f"{lab}: RMS {rms:.2f} m", fontsize=9, loc="left")
    axes[-1].set_xlabel("time [h]")
    fig.suptitle(title or "Measurements minus posterior-mean trajectory", fontsize=10)
    return save_figure(fig, path)


def write_figures(posterior, out_dir: str | Path, *, truth: dict | None = None, sigma_m: float | None = None,
                  segments_s=None) -> dict[str, Path]:
    """All posterior figures into ``out_dir``: ``posterior_marginals.png``,
    ``thrust_drag_scatter.png`` and (when residuals were computed) ``fit_residuals.png``, whose
    title names the fixes the outlier screen rejected or flagged (file lines)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "marginals": plot_marginals(posterior, out / "posterior_marginals.png", truth),
        "thrust_drag": plot_thrust_drag(posterior, out / "thrust_drag_scatter.png", truth),
    }
    r = posterior.residuals
    if r and "residual_rsw_m" in r:
        o = posterior.outliers or {}
        tags = [f"{what} {', '.join(f['line'] for f in o[key])}" for key, what in
                (("rejected", "rejected"), ("flagged", "flagged")) if o.get(key)]
        title = f"Fit residuals, {posterior.scenario_name}" + (f" ({'; '.join(tags)})" if tags else "")
        paths["residuals"] = plot_residuals(r["times_s"], r["residual_rsw_m"], out / "fit_residuals.png",
                                            sigma_m, segments_s, title)
    return paths
