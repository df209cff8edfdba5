"""The test statistics of ``thrust-oed diagnose``: Holm's correction, the Ljung-Box
whiteness test, the chi^2/dof gap with its acceptance interval, and the canonical
correlation that decides whether two candidate effects are ambiguous.

The residuals they act on are the whitened innovations of
:mod:`inference.workflows.diagnose.fit` (seed 000 Eq. 5 residuals, Eq. 3 order, whitened
by the noise-plus-modelling-error covariance of Eqs. 9-10).
"""

from __future__ import annotations

import numpy as np
from scipy import stats

from inference.estimation.enkf import chi2_interval

__all__ = ["canonical_correlation", "gap_bounds", "gap_statistics", "holm", "ljung_box"]


def holm(p_values) -> np.ndarray:
    """Holm step-down adjusted p-values (family-wise error control).

    Args:
        p_values: (k,) raw p-values.

    Returns:
        (k,) adjusted p-values, in the input order.

    Example:
        >>> holm([0.01, 0.04, 0.03]).round(2).tolist()
        [0.03, 0.06, 0.06]
    """
    p = np.asarray(p_values, dtype=float)
    n = p.size
    if n == 0:
        return p
    order = np.argsort(p)
    adj = np.empty(n)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (n - rank) * p[i]))
        adj[i] = running
    return adj


def ljung_box(x, lags: int) -> tuple[float, float]:
    """Ljung-Box Q statistic of a series and its p-value (chi^2 with ``lags`` dof).

    Args:
        x: (n,) series (e.g. whitened innovations, dimensionless).
        lags: number of autocorrelation lags (clipped to ``[1, n - 2]``).

    Returns:
        ``(Q, p_value)``; ``(0, 1)`` for a constant series.
    """
    x = np.asarray(x, dtype=float).reshape(-1)
    n = x.size
    lags = int(max(1, min(lags, n - 2)))
    x = x - x.mean()
    d = np.dot(x, x)
    if d == 0:
        return 0.0, 1.0
    rho = np.array([np.dot(x[k:], x[:-k]) / d for k in range(1, lags + 1)])
    Q = n * (n + 2) * np.sum(rho**2 / (n - np.arange(1, lags + 1)))
    return float(Q), float(stats.chi2.sf(Q, lags))


def gap_bounds(dof: int, alpha: float) -> tuple[float, float]:
    """Two-sided acceptance interval of chi^2/dof (:func:`inference.estimation.enkf.chi2_interval` / dof).

    Args:
        dof: degrees of freedom (data rows minus estimated parameters).
        alpha: significance level.

    Returns:
        ``(lower, upper)`` bounds on chi^2/dof.
    """
    lo, hi = chi2_interval(dof, alpha)
    return lo / dof, hi / dof


def gap_statistics(fit, alpha: float) -> dict:
    """The gap of a fit: chi^2, dof, chi^2/dof, its acceptance bounds, the Ljung-Box test of
    the whitened data residuals (at most 20 lags, one per 5 residuals) and whether the gap
    is closed: chi^2/dof at most the upper bound (a value below the interval means the
    modelling-error covariance is conservative, not that something is missing) and the
    residuals white (Ljung-Box p >= alpha / 2).  Each test spends alpha / 2 (the upper
    bound is the two-sided interval's), so a consistent model is called open with
    probability at most alpha.

    Args:
        fit: :class:`inference.workflows.diagnose.fit.Fit`.
        alpha: significance level of the bounds and of the gap test.

    Returns:
        dict with ``chi2, dof, chi2_dof, bounds, closed, ljung_box_Q, ljung_box_p`` and
        ``open`` (what keeps it open: plain sentences, empty when closed).
    """
    lo, hi = gap_bounds(fit.dof, alpha)
    zw = fit.z[:fit.n_data]
    Q, p = ljung_box(zw, min(20, zw.size // 5))
    why = []
    if fit.chi2_dof > hi:
        why.append(f"chi^2/dof {fit.chi2_dof:.3f} above its bound {hi:.3f}")
    if p < alpha / 2:
        why.append(f"residuals not white (Ljung-Box p {p:.2g} < {alpha / 2:g})")
    return {"chi2": fit.chi2, "dof": fit.dof, "chi2_dof": fit.chi2_dof, "bounds": [lo, hi],
            "closed": not why, "ljung_box_Q": Q, "ljung_box_p": p, "open": why}


def canonical_correlation(U1: np.ndarray, U2: np.ndarray) -> float:
    """Largest canonical correlation between two orthonormal column bases (n, k1), (n, k2)."""
    s = np.linalg.svd(U1.T @ U2, compute_uv=False)
    return float(s[0]) if s.size else 0.0
