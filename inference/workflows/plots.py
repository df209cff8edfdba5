"""Posterior figures of ``thrust-oed infer`` (matplotlib, Agg backend).

* :func:`plot_marginals` -- marginal histograms of every parameter with a Gaussian fit
  (dash-dot, as seed 000 Figs. 6-7) and the true value only when a truth file gives it;
* :func:`plot_thrust_drag` -- posterior members' thrust versus drag (seed 000 Fig. 8);
* :func:`plot_residuals` -- measurements minus the posterior-mean trajectory on the
  radial / along-track / cross-track axes, with the GPS-noise band and the band the fit
  predicts for noise plus modelling error (:func:`inference.estimation.fit.residual_band_rsw`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from inference.workflows.figures import pyplot, save_figure
from inference.workflows.headline import pm
from oed.frames import RSW_AXES
from oed.parameters import is_thrust, parameter_group, parameter_unit

TRUTH_LABEL = "truth (from the truth file)"

__all__ = ["plot_marginals", "plot_thrust_drag", "plot_residuals", "write_figures"]


def _label(name: str) -> str:
    return f"{name} [{parameter_unit(name)}]"


def plot_marginals(posterior, path: str | Path, truth: dict | None = None, bins: int = 40) -> Path:
    """Histogram of each parameter's posterior marginal with its Gaussian fit.

    Args:
        posterior: :class:`inference.estimation.posterior.Posterior`.
        path: output image.
        truth: optional ``{name: true value}`` from a truth file, drawn as a labelled
            vertical line (nothing is drawn without it).
    """
    plt = pyplot()
    names = posterior.parameters
    E = posterior.ensemble
    p = len(names)
    ncol = min(4, p)
    nrow = math.ceil(p / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.4 * ncol, 2.8 * nrow), squeeze=False)
    legend_done = False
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
            ax.axvline(float(truth[name]) - offset, color="C3", lw=1.2, label=TRUTH_LABEL)
            if not legend_done:  # one legend for the figure
                ax.legend(fontsize=7, loc="upper right")
                legend_done = True
        ax.set_xlabel(_label(name) + (" - mean" if offset else ""))
        ax.set_title(f"{pm(mu, sd)} {parameter_unit(name)}" if not offset
                     else f"sigma {sd:.3g} {parameter_unit(name)}", fontsize=9)
        ax.set_ylabel("density")
        ax.set_yticks([])
        ax.locator_params(axis="x", nbins=4)  # a velocity's offsets in m/s have long labels: fewer keep them apart
    for k in range(p, nrow * ncol):
        axes[k // ncol][k % ncol].axis("off")
    kind = (f"{posterior.ensemble_size} members" if posterior.ensemble_size else
            f"{posterior.ensemble.shape[0]} samples of the Gaussian posterior")
    fig.suptitle(f"Posterior marginals, {posterior.scenario_name}, {posterior.method} ({kind}); "
                 "dash-dot: Gaussian of the same mean and sigma", fontsize=10)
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
            ax.plot(E[:, xi], E[:, names.index(a)], ".", ms=2, alpha=0.5, color="C0", label="posterior members")
            ax.set_xlabel(_label("drag"))
            rho = posterior.summary.correlation[xi, names.index(a)]
            ax.set_title(f"{a} against drag: correlation {rho:+.2f}", fontsize=9)
            if truth and truth.get("drag") is not None and truth.get(a) is not None:
                ax.plot([truth["drag"]], [truth[a]], "r*", ms=10, label=TRUTH_LABEL)
            ax.legend(fontsize=8)
        else:
            ax.hist(E[:, names.index(a)], bins=40, color="0.7")
            ax.set_xlabel("(drag not estimated)")
        ax.set_ylabel(_label(a))
    if not thrust:
        axes[0][0].text(0.5, 0.5, "no thrust segments", ha="center", transform=axes[0][0].transAxes)
    # no-break spaces: a title too wide for one panel wraps before the parenthesis, not inside it
    note = f"({posterior.method}; seed 000 Fig. 8)".replace(" ", "\u00a0")
    fig.suptitle(f"Thrust against drag, {posterior.scenario_name} {note}", fontsize=10)
    return save_figure(fig, path)


def plot_residuals(times_s, residual_rsw_m, path: str | Path, sigma_m: float | None = None,
                   segments_s=None, title: str = "", band_rsw_m=None) -> Path:
    """Measured minus posterior-mean positions on the radial, along-track and cross-track axes.

    Args:
        times_s: ``(m,)`` measurement times, s.
        residual_rsw_m: ``(m, 3)`` residuals, m.
        sigma_m: GPS noise 1-sigma per axis, m (drawn as the inner band).
        segments_s: ``(k, 2)`` thrust-on intervals, s (shaded).
        title: the figure title.
        band_rsw_m: ``(m, 3)`` predicted 1-sigma of the residuals with noise plus modelling
            error (:func:`inference.estimation.fit.residual_band_rsw`), drawn as +/-1 and
            +/-2 sigma bands: a correct fit keeps ~68 % and ~95 % of its points inside.
    """
    plt = pyplot()
    t_h = np.asarray(times_s, dtype=float) / 3600.0
    res = np.asarray(residual_rsw_m, dtype=float)
    band = None if band_rsw_m is None else np.asarray(band_rsw_m, dtype=float)
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 7.0), sharex=True)
    for k, lab in enumerate(RSW_AXES):
        ax = axes[k]
        if segments_s is not None:
            for j, (a, b) in enumerate(np.asarray(segments_s, dtype=float).reshape(-1, 2)):
                ax.axvspan(a / 3600.0, b / 3600.0, color="C1", alpha=0.08, label="thrust on" if j == 0 else None)
        text = ""
        if band is not None:
            ax.fill_between(t_h, -2 * band[:, k], 2 * band[:, k], color="C2", alpha=0.12, lw=0,
                            label="predicted 2-sigma: noise + modelling error")
            ax.fill_between(t_h, -band[:, k], band[:, k], color="C2", alpha=0.25, lw=0,
                            label="predicted 1-sigma: noise + modelling error")
            text = f", {100 * np.mean(np.abs(res[:, k]) <= band[:, k]):.0f} % inside 1-sigma"
        if sigma_m:
            ax.axhspan(-sigma_m, sigma_m, color="0.6", alpha=0.35, lw=0, label=f"GPS noise 1-sigma ({sigma_m:.3g} m)")
        ax.axhline(0.0, color="0.4", lw=0.6)
        ax.plot(t_h, res[:, k], "o-", ms=3, lw=0.7, color="C0", label="measured - fitted")
        rms = float(np.sqrt(np.mean(res[:, k] ** 2)))
        ax.set_ylabel(f"{lab} [m]")
        ax.set_title(f"{lab}: RMS {rms:.3g} m{text}", fontsize=9, loc="left")
    axes[1].legend(fontsize=7, loc="upper left", ncol=2)  # early along-track residuals are small: room there
    axes[-1].set_xlabel("time since the epoch [h]")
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
        title = f"Fit residuals, {posterior.scenario_name} ({'; '.join([posterior.method, *tags])})"
        paths["residuals"] = plot_residuals(r["times_s"], r["residual_rsw_m"], out / "fit_residuals.png",
                                            sigma_m, segments_s, title, r.get("band_rsw_m"))
    return paths
