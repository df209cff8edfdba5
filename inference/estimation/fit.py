"""Goodness of fit of an estimate: the residuals of its trajectory and the chi-square test
every estimation method reports under the same keys (``posterior.json["fit"]``).

For the measured positions ``r_j`` and the model positions ``r(t_j; psi_hat)`` of the
estimate (no process noise), with the residual vector ``e`` in seed 000's Eq. 3 order and
the measurement covariance ``R`` of the method's metric,

    chi2 = e^T R^-1 e,      dof = 3m - p_free,      chi2 / dof ~ 1 +/- sqrt(2 / dof)

(``R = sigma^2 I`` for the ensemble methods and the batch fit; ``sigma^2 I`` plus the
Gaussian-process modelling error of Section 5 for the linearised fit).  If the model and
the noise describe the data, ``chi2`` follows a chi-square law with ``dof`` degrees of
freedom; its two-sided 95 % interval divided by ``dof`` is ``chi2_per_dof_bounds_95``.
"""

from __future__ import annotations

import numpy as np

from inference.estimation.enkf import chi2_interval
from oed.frames import inertial_to_rsw

__all__ = ["FIT_KEYS", "fit_statistics", "no_fit"]

FIT_KEYS = ("metric", "chi2", "dof", "chi2_per_dof", "chi2_per_dof_bounds_95", "measurement_components",
            "residual_rms_m", "residual_rms_rsw_m", "residual_max_abs_rsw_m")
"""The keys of ``posterior.json["fit"]``, the same for every method."""


def fit_statistics(times_s, residual_m, states, *, chi2: float, free_parameters: int,
                   metric: str) -> tuple[dict, dict]:
    """The fit summary of an estimate and its residual arrays.

    Args:
        times_s: ``(m,)`` measurement times, s since the epoch.
        residual_m: ``(m, 3)`` measured minus model GCRF positions, m.
        states: ``(m, 6)`` model GCRF states at the measurement times (m, m/s), for the
            projection of the residuals on the radial / along-track / cross-track axes.
        chi2: ``e^T R^-1 e`` of the residuals in the method's metric (dimensionless).
        free_parameters: number of estimated (not fixed) parameters ``p_free``.
        metric: description of ``R`` (e.g. ``"sigma^2 I"``).

    Returns:
        ``(fit, residuals)``: ``fit`` has the keys :data:`FIT_KEYS` (RMS and largest residual
        per RSW axis in m); ``residuals`` holds ``times_s``, ``residual_m`` and
        ``residual_rsw_m`` (m, 3) for the figures.
    """
    res = np.asarray(residual_m, dtype=float)
    st = np.asarray(states, dtype=float)
    rsw = inertial_to_rsw(st[:, :3], st[:, 3:6], res)
    dof = int(res.size - free_parameters)
    if dof < 1:
        raise ValueError(f"free_parameters: {free_parameters} parameters leave no degree of freedom "
                         f"in {res.size} measurement components")
    fit = {
        "metric": metric,
        "chi2": float(chi2),
        "dof": dof,
        "chi2_per_dof": float(chi2) / dof,
        "chi2_per_dof_bounds_95": [b / dof for b in chi2_interval(dof, 0.05)],
        "measurement_components": int(res.size),
        "residual_rms_m": float(np.sqrt(np.mean(res**2))),
        "residual_rms_rsw_m": np.sqrt(np.mean(rsw**2, axis=0)),
        "residual_max_abs_rsw_m": np.max(np.abs(rsw), axis=0),
    }
    return fit, {"times_s": np.asarray(times_s, dtype=float), "residual_m": res, "residual_rsw_m": rsw}


def no_fit(metric: str) -> dict:
    """The fit summary when the residuals were not computed: the keys of
    :data:`FIT_KEYS`, all ``None`` but ``metric``."""
    return {k: (metric if k == "metric" else None) for k in FIT_KEYS}
