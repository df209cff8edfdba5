"""One thruster over many firings: the common thrust, its drift and the firing-to-firing
spread, from the per-firing thrust posterior.

A campaign's fit estimates one thrust ``a_j`` per firing (seed 000 Eq. 4, one parameter per
segment).  When the physics says one thruster (``[maneuver] thrust_model = "common"``), the
firings are modelled as draws about a common thrust that may drift slowly:

    a_j = a_0 + d tau_j + delta_j,      delta_j ~ N(0, s^2),

with ``tau_j`` the firing's mid time from the campaign's mean firing time (days), ``s`` the
spread of the thrust from firing to firing (a random effect).  The fit gives
``a_hat ~ N(a, C)`` (C the thrust block of its posterior covariance, correlations between
firings included; the fit's priors on the a_j are broad, so this is their likelihood), hence
the generalised least-squares (random-effects) estimate

    V = C + s^2 I,   beta = (X^T V^-1 X)^-1 X^T V^-1 a_hat,   Cov(beta) = (X^T V^-1 X)^-1,

``X = [1, tau]`` (``[1]`` without the drift), for a known ``s`` (the scenario's
``firing_spread_um_s2``).  When ``s`` is not given it is integrated out under a flat prior on
``[0, 5 x scale]`` (Gelman 2006's recommendation for a hierarchical standard deviation; the
scale is the larger of the firings' scatter and their error bars): with the restricted
likelihood of ``s`` (Patterson and Thompson 1971) as its posterior on a grid, the common
thrust's mean and covariance are the mixture's.  A plug-in estimate of ``s`` would be
over-confident: from eight firings it gave normalised errors of std 1.47 where the
marginal gives 0.92 (tests/estimation/test_common_thrust.py).  The homogeneity test is
Cochran's: with ``s = 0`` the residual ``Q = r^T C^-1 r`` is chi^2 with ``n - rank X``
degrees of freedom if the firings share one thrust (and drift); a small p-value says that
the thrust differs from firing to firing beyond the error bars.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from oed.parameters import thrust_name

__all__ = ["HOMOGENEITY_ALPHA", "common_thrust", "common_thrust_of"]

HOMOGENEITY_ALPHA = 0.01
"""Below this p-value of the homogeneity test the firings are reported as differing."""


def _gls(a, V, X):
    L = scipy.linalg.cho_factor(V, lower=True)
    ViX = scipy.linalg.cho_solve(L, X)
    F = X.T @ ViX
    beta = np.linalg.solve(F, ViX.T @ a)
    return beta, np.linalg.inv(F), L


SPREAD_GRID = 200
"""Points of the spread's grid when it is integrated out."""


def _marginal(a, C, X):
    """Mean and covariance of beta, and the spread's posterior mean and 95 % interval, with the
    spread integrated out (module docstring), on every grid point at once: with ``C = U L U^T``,
    ``V_s = U (L + s^2) U^T``."""
    lam, U = np.linalg.eigh(C)
    ya, Xu = U.T @ a, U.T @ X
    scale = float(np.sqrt(max(np.var(a), np.mean(lam), 1e-300)))
    grid = np.linspace(0.0, 5.0 * scale, SPREAD_GRID)
    w_inv = 1.0 / (lam[None, :] + grid[:, None] ** 2)                      # (G, n): V_s^-1 in U's basis
    F = np.einsum("ip,gi,iq->gpq", Xu, w_inv, Xu)
    covb = np.linalg.inv(F)
    B = np.einsum("gpq,ip,gi,i->gq", covb, Xu, w_inv, ya)
    r = ya[None, :] - np.einsum("ip,gp->gi", Xu, B)
    nll = np.sum(np.log(lam[None, :] + grid[:, None] ** 2), axis=1) + np.linalg.slogdet(F)[1] \
        + np.einsum("gi,gi,gi->g", r, w_inv, r)                            # -2 log restricted likelihood
    w = np.exp(-0.5 * (nll - nll.min()))
    w /= w.sum()
    mean = w @ B
    cov = np.einsum("g,gjk->jk", w, covb) + np.einsum("g,gj,gk->jk", w, B, B) - np.outer(mean, mean)
    cdf = np.cumsum(w)
    return mean, 0.5 * (cov + cov.T), float(w @ grid), [float(np.interp(q, cdf, grid)) for q in (0.025, 0.975)]


def common_thrust(mean_um_s2, covariance, mid_times_h, *, drift: bool = True,
                  spread_um_s2: float | None = None) -> dict:
    """The common thrust of a campaign's firings (module docstring).

    Args:
        mean_um_s2: ``(n,)`` per-firing thrust estimates, um/s^2.
        covariance: ``(n, n)`` their posterior covariance, (um/s^2)^2.
        mid_times_h: ``(n,)`` each firing's mid time, h from the epoch.
        drift: estimate a linear drift (needs n >= 3).
        spread_um_s2: the known firing-to-firing spread (1-sigma); None: integrated out.

    Returns:
        dict: ``thrust_um_s2`` and ``sigma_um_s2`` (the common thrust at ``reference_time_h``),
        ``drift_um_s2_per_day`` and its sigma (None without drift), ``spread_um_s2`` (given, or
        its posterior mean with ``spread_interval_95_um_s2``) and ``spread_source``, ``homogeneity`` (``chi2``, ``dof``, ``p_value``), ``consistent``
        (p >= :data:`HOMOGENEITY_ALPHA`), ``covariance`` of (thrust, drift), ``message``.

    Raises:
        ValueError: fewer firings than the model needs, or inputs of mismatched shapes.
    """
    a = np.asarray(mean_um_s2, dtype=float).reshape(-1)
    C = np.asarray(covariance, dtype=float)
    t = np.asarray(mid_times_h, dtype=float).reshape(-1)
    n, p = a.size, 2 if drift else 1
    if C.shape != (n, n) or t.shape != (n,):
        raise ValueError(f"common thrust: expected {n} firings' means, a ({n}, {n}) covariance and {n} mid times, "
                         f"got {C.shape} and {t.shape}")
    if n < p + 1:
        raise ValueError(f"maneuver.thrust_model = 'common': needs at least {p + 1} firings "
                         f"({'a common thrust and a drift' if drift else 'a common thrust'} and one to test them), "
                         f"got {n}" + ("; set maneuver.thrust_drift = false" if drift and n == 2 else ""))
    if spread_um_s2 is not None and not (np.isfinite(spread_um_s2) and spread_um_s2 >= 0):
        raise ValueError(f"maneuver.firing_spread_um_s2: expected a spread >= 0 in um/s^2, got {spread_um_s2!r}")
    t_ref = float(np.mean(t))
    X = np.column_stack([np.ones(n), (t - t_ref) / 24.0])[:, :p]
    beta0, _, L0 = _gls(a, C, X)
    r0 = a - X @ beta0
    Q = float(r0 @ scipy.linalg.cho_solve(L0, r0))
    from scipy.stats import chi2  # ~1 s to import: only where a common thrust is tested

    pval = float(chi2.sf(Q, n - p))
    if spread_um_s2 is None:
        beta, covb, s, s_interval = _marginal(a, C, X)
    else:
        s, s_interval = float(spread_um_s2), None
        beta, covb, _ = _gls(a, C + s * s * np.eye(n), X)
    consistent = pval >= HOMOGENEITY_ALPHA
    sig = np.sqrt(np.diag(covb))
    msg = (f"common thrust {beta[0]:.4g} +/- {sig[0]:.2g} um/s^2 at {t_ref:.4g} h"
           + (f", drift {beta[1]:+.3g} +/- {sig[1]:.2g} um/s^2 per day" if drift else "")
           + (f"; the {n} firings agree with one thrust (chi^2 {Q:.1f} for {n - p} dof, p = {pval:.2g})" if consistent
              else f"; the {n} firings differ beyond their error bars (chi^2 {Q:.1f} for {n - p} dof, p = {pval:.2g}): "
                   f"spread {s:.3g} um/s^2 from firing to firing"
                   + (f" (95 % {s_interval[0]:.2g}-{s_interval[1]:.2g})" if s_interval else " (scenario)")))
    return {"model": "common thrust" + (" + linear drift" if drift else "") + " + per-firing spread",
            "firings": n, "reference_time_h": t_ref,
            "thrust_um_s2": float(beta[0]), "sigma_um_s2": float(sig[0]),
            "drift_um_s2_per_day": float(beta[1]) if drift else None,
            "drift_sigma_um_s2_per_day": float(sig[1]) if drift else None,
            "covariance": covb, "spread_um_s2": s, "spread_interval_95_um_s2": s_interval,
            "spread_source": "integrated out (flat prior)" if spread_um_s2 is None else "scenario",
            "homogeneity": {"chi2": Q, "dof": n - p, "p_value": pval}, "consistent": bool(consistent),
            "message": msg}


def common_thrust_of(posterior, maneuver) -> dict | None:
    """:func:`common_thrust` of a posterior's firings under the scenario's ``[maneuver]``
    ``thrust_model = "common"`` (None for the default ``"per-firing"``)."""
    if maneuver.thrust_model != "common":
        return None
    n = maneuver.n_segments
    names = [thrust_name(j) for j in range(n)]
    idx = [posterior.parameters.index(k) for k in names]
    mean = np.asarray(posterior.summary.mean)[idx]
    cov = np.asarray(posterior.summary.covariance)[np.ix_(idx, idx)]
    mid = maneuver.segments_s.mean(axis=1) / 3600.0
    drift = maneuver.thrust_drift if maneuver.thrust_drift is not None else n >= 3
    return common_thrust(mean, cov, mid, drift=drift, spread_um_s2=maneuver.firing_spread_um_s2)
