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

**The predicted residual band** (:func:`residual_band_rsw`, drawn by ``fit_residuals.png``):
for a Gaussian fit with prior, the residual ``e = y - J psi_hat`` has the covariance

    cov(e) = R S^-1 R = R - J P J^T,      S = J P0 J^T + R,

(``P0`` prior, ``P`` posterior covariance; ``R`` noise plus modelling error): smaller than
``R`` by what the fit absorbs.  Its per-fix 3 x 3 blocks, turned into radial /
along-track / cross-track, give the 1-sigma band a correct fit's residuals stay in.
"""

from __future__ import annotations

import numpy as np

from inference.estimation.enkf import chi2_interval
from oed.frames import inertial_to_rsw, rsw_basis

__all__ = ["FIT_KEYS", "fit_statistics", "no_fit", "time_blocks", "residual_band_rsw"]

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


def time_blocks(covariance, m: int) -> np.ndarray:
    """The ``(m, 3, 3)`` per-fix x/y/z blocks of a ``(3m, 3m)`` covariance in seed 000's
    Eq. 3 order (all x, then all y, then all z).

    Args:
        covariance: ``(3m, 3m)`` covariance, m^2.
        m: number of fixes.

    Returns:
        ``(m, 3, 3)`` blocks, m^2.
    """
    C = np.asarray(covariance, dtype=float)
    if C.shape != (3 * m, 3 * m):
        raise ValueError(f"covariance: expected shape ({3 * m}, {3 * m}) for {m} fixes, got {C.shape}")
    idx = np.arange(m)
    return C.reshape(3, m, 3, m)[:, idx, :, idx]  # advanced indices first: (m, 3, 3)


def residual_band_rsw(blocks_m2, states) -> np.ndarray:
    """Predicted 1-sigma of the residuals per fix on the radial / along-track / cross-track
    axes (module docstring: ``R - J P J^T`` per fix).

    Args:
        blocks_m2: ``(m, 3, 3)`` per-fix GCRF covariance blocks of the residuals, m^2
            (:func:`time_blocks`).
        states: ``(m, 6)`` model GCRF states at the fixes (m, m/s), for the local axes.

    Returns:
        ``(m, 3)`` 1-sigma, m (a negative variance from round-off is shown as 0).
    """
    st = np.asarray(states, dtype=float)
    M = rsw_basis(st[:, :3], st[:, 3:6])  # (m, 3, 3), rows R, S, W
    C = np.einsum("mij,mjk,mlk->mil", M, np.asarray(blocks_m2, dtype=float), M)
    return np.sqrt(np.clip(np.einsum("mii->mi", C), 0.0, None))
