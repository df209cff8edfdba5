"""Glitched fixes: per-fix outlier scores after a fit, in the metric of measurement noise
plus modelling error, and the list a fit reports (``posterior.json["outliers"]``).

**Score.**  Linearised about the fit, the data are ``y = f + J delta + eps`` with
``eps ~ N(0, Sigma)``, ``Sigma = R + J_n Sigma_n J_n^T`` (noise plus the Gaussian-process
modelling error of seed 000 Section 5), and a Gaussian prior of precision ``P^-1`` on
``delta`` (zero for the initial position and velocity, whose seed 000 prior is centred on the
first two fixes and so would hide a glitch in either).  A glitch ``b`` at fix ``i`` is the mean
shift ``y_i + b``; its score test is the leave-one-out residual of fix ``i`` given the others,

    u = Q r,   Q = Sigma^-1 - Sigma^-1 J (J^T Sigma^-1 J + P^-1)^-1 J^T Sigma^-1,
    d_i^2 = u_i^T (Q_ii)^-1 u_i  ~  chi^2(3)  for a clean fix,

with ``r`` the residual ``y - f`` of the fit plus ``J (psi_hat - psi_prior)`` (the prior's
centre; the flat directions drop out of ``Q r``) and ``u_i``, ``Q_ii`` the fix's 3-vector and
3x3 block.  ``d_i`` is reported as the normal deviate of the same tail probability,
``sigma_i = Phi^-1(1 - sf_chi2(3)(d_i^2) / 2)``, so "5 sigma" means the two-sided 5-sigma
probability 5.7e-7.  The statistic is invariant under per-fix linear maps of the data, so it
may be computed on whitened vectors.

**Masking.**  Correlated modelling error spreads one glitch's leave-one-out residual onto its
neighbours, so :func:`screen` flags the worst fix above the threshold, drops it (restricting
``Sigma``, ``J`` and ``r`` to the others is exactly the model without it), recomputes and
repeats until no fix is above.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.special

from oed.parameters import parameter_group

__all__ = [
    "chi2_3_sigma",
    "fix_sigmas",
    "outlier_summary",
    "scoring_prior",
    "screen",
    "screen_fit",
    "screen_chunks",
    "worst_fixes",
]

DATA_CENTRED_GROUPS = ("position", "velocity")
"""Parameter groups whose seed 000 prior is centred on the data (the first two fixes): flat
in the score, so that a glitch in those fixes is not hidden by the prior."""


def chi2_3_sigma(d2) -> np.ndarray:
    """The normal deviate ``Phi^-1(1 - sf/2)`` of the chi^2(3) tail ``sf(d2)``, stable for
    large ``d2`` (``sf = 2 Phi(-sqrt x) + sqrt(2x/pi) exp(-x/2)`` in logarithms)."""
    x = np.maximum(np.asarray(d2, dtype=float), 1e-300)
    logsf = np.logaddexp(np.log(2.0) + scipy.special.log_ndtr(-np.sqrt(x)), 0.5 * np.log(2 * x / np.pi) - x / 2)
    return -scipy.special.ndtri_exp(logsf - np.log(2.0))


def fix_sigmas(residual, covariance, jacobian, prior_precision) -> np.ndarray:
    """Outlier score of every fix (see the module docstring).

    Args:
        residual: ``(3k,)`` ``r`` in Eq. 3 order of the k fixes (any per-fix linear units).
        covariance: ``(3k, 3k)`` ``Sigma`` in the same units.
        jacobian: ``(3k, p)`` ``J`` (per unit of each parameter).
        prior_precision: ``(p,)`` diagonal prior precision, 0 for a flat direction.

    Returns:
        ``(k,)`` scores in equivalent normal sigmas.
    """
    r = np.asarray(residual, dtype=float)
    k = r.size // 3
    L = scipy.linalg.cholesky(np.asarray(covariance, dtype=float), lower=True)
    A = scipy.linalg.solve_triangular(L, jacobian, lower=True)
    z = scipy.linalg.solve_triangular(L, r, lower=True)
    H = A.T @ A + np.diag(np.asarray(prior_precision, dtype=float))
    Hinv = np.linalg.pinv(H, rcond=1e-13, hermitian=True)
    w = z - A @ (Hinv @ (A.T @ z))  # M z, M = I - A H^-1 A^T
    u = scipy.linalg.solve_triangular(L, w, lower=True, trans="T")
    Linv = scipy.linalg.solve_triangular(L, np.eye(r.size), lower=True)
    rows = np.arange(3)[None, :] * k + np.arange(k)[:, None]  # (k, 3) Eq. 3 rows of each fix
    d2 = np.empty(k)
    for i, ri in enumerate(rows):
        Li = Linv[:, ri]
        Qii = Li.T @ Li - (Li.T @ A) @ Hinv @ (A.T @ Li)
        d2[i] = float(u[ri] @ np.linalg.solve(Qii, u[ri]))
    return chi2_3_sigma(d2)


def screen(residual, covariance, jacobian, prior_precision, threshold_sigma: float) -> tuple[np.ndarray, list]:
    """Flag fixes one at a time, worst first, until none is above ``threshold_sigma``.

    Args:
        residual, covariance, jacobian, prior_precision: as :func:`fix_sigmas`, all fixes.
        threshold_sigma: the flagging threshold (equivalent normal sigmas, > 0).

    Returns:
        ``(sigmas (k,), flagged)``: every fix's score (a flagged fix: at the pass that
        flagged it; the others: with all flagged fixes removed) and the flagged indices in
        the order found.
    """
    if not threshold_sigma > 0:
        raise ValueError(f"outlier threshold: expected a positive number of sigmas, got {threshold_sigma!r}")
    r = np.asarray(residual, dtype=float)
    k = r.size // 3
    p = np.asarray(jacobian).shape[1]
    keep = np.arange(k)
    sig = np.zeros(k)
    flagged: list[int] = []
    while 3 * keep.size > p + 3:  # data left for a fit
        rows = (np.arange(3)[:, None] * k + keep[None, :]).reshape(-1)
        s = fix_sigmas(r[rows], covariance[np.ix_(rows, rows)], jacobian[rows], prior_precision)
        sig[keep] = s
        worst = int(np.argmax(s))
        if s[worst] <= threshold_sigma:
            break
        flagged.append(int(keep[worst]))
        keep = np.delete(keep, worst)
    return sig, flagged


def scoring_prior(spec, free) -> tuple[np.ndarray, np.ndarray]:
    """``(centre, precision)`` of the free parameters for the score: the prior's centre and
    ``1 / sigma^2``, with zero precision for :data:`DATA_CENTRED_GROUPS`.

    Args:
        spec: the fit's :class:`inference.estimation.priors.PriorSpec`.
        free: ``(p,)`` booleans, the estimated parameters.
    """
    idx = np.nonzero(free)[0]
    prec = np.array([0.0 if parameter_group(spec.names[i]) in DATA_CENTRED_GROUPS else spec.sigma[i] ** -2.0
                     for i in idx])
    return spec.center[idx], prec


def screen_fit(obs, residual_m, covariance_w, jacobian_w, psi_hat, spec, free, threshold_sigma: float,
               metric: str) -> dict:
    """Screen one fit and summarise it (:func:`screen`, :func:`outlier_summary`).

    Args:
        obs: the fit's observations.
        residual_m: ``(m, 3)`` the fit's GCRF residuals, m.
        covariance_w: ``(3m, 3m)`` noise plus modelling error of the whitened data
            (:meth:`inference.estimation.observations.Observations.whiten`).
        jacobian_w: ``(3m, p_free)`` whitened sensitivities to the free parameters.
        psi_hat: ``(p,)`` the estimate; spec, free: the prior and the estimated parameters.
        threshold_sigma, metric: as :func:`outlier_summary`.
    """
    from oed.measurements import measurement_vector

    centre, prec = scoring_prior(spec, free)
    r = obs.whiten(measurement_vector(residual_m)) + jacobian_w @ (np.asarray(psi_hat)[free] - centre)
    sigmas, flagged = screen(r, covariance_w, jacobian_w, prec, threshold_sigma)
    return outlier_summary(obs, sigmas, flagged, threshold_sigma, metric, residual_m)


def screen_chunks(obs, residual_m, chunk_covariances, jacobian, psi_hat, spec, free, threshold_sigma: float,
                  metric: str) -> dict:
    """:func:`screen_fit` chunk by chunk, for a long arc whose covariance is never held whole
    (:class:`inference.estimation.chained.ChainedWhitener`): each chunk's fixes are scored in
    their marginal covariance, given the others in the chunk and the prior (the information of
    the other chunks is left out, so a score is, if anything, smaller).

    Args:
        obs, residual_m, psi_hat, spec, free, threshold_sigma, metric: as :func:`screen_fit`.
        chunk_covariances: iterable of ``(fixes, R_cc)``, the chunk's fixes and their marginal
            covariance with rows fix-major (``3 j + axis``), m^2.
        jacobian: ``(3m, p_free)`` sensitivities to the free parameters, Eq. 3 order (not whitened).
    """
    from oed.measurements import measurement_vector, vector_rows

    centre, prec = scoring_prior(spec, free)
    m = obs.count
    sig, flagged = np.zeros(m), []
    for fixes, R_cc in chunk_covariances:
        n = fixes.size
        to_eq3 = vector_rows(n, np.arange(n), fix_major=True)  # fix-major -> Eq. 3
        C = np.empty_like(R_cc)
        C[np.ix_(to_eq3, to_eq3)] = R_cc
        sub = obs.subset(fixes)
        Jw = sub.whiten(np.asarray(jacobian)[vector_rows(m, fixes)].T).T
        r = sub.whiten(measurement_vector(residual_m[fixes])) + Jw @ (np.asarray(psi_hat)[free] - centre)
        try:
            s, f = screen(r, sub.whiten(sub.whiten(C).T), Jw, prec, threshold_sigma)
        except np.linalg.LinAlgError as exc:
            t = obs.times_s[fixes]
            raise ArithmeticError(  # exit 4, an internal failure, with this step named
                f"outlier screen: the marginal covariance of fixes {int(fixes[0])}-{int(fixes[-1])} "
                f"({t[0] / 3600:g}-{t[-1] / 3600:g} h) is not positive definite to rounding ({exc}); the modelling "
                "error the orbit carries from the earlier chunks dwarfs the GPS noise there. An internal limit, "
                "not bad input: fit a shorter arc, or sparser fixes") from exc
        sig[fixes] = s
        flagged += [int(fixes[i]) for i in f]
    return outlier_summary(obs, sig, flagged, threshold_sigma, metric, residual_m)


def outlier_summary(obs, sigmas, flagged, threshold_sigma: float, metric: str, residual_m, *,
                    worst: int = 3) -> dict:
    """``posterior.json["outliers"]`` of one fit.

    Args:
        obs: the fit's :class:`inference.estimation.observations.Observations`.
        sigmas, flagged: :func:`screen`'s outputs.
        threshold_sigma: the threshold used.
        metric: what ``Sigma`` was (e.g. ``"R + GP modelling error"``).
        residual_m: ``(m, 3)`` the fit's GCRF residuals, m.
        worst: how many of the worst fixes to list.

    Returns:
        ``{"threshold_sigma", "metric", "flagged": [fix...], "worst": [fix...], "rejected": [],
        "refits": 0}``; a fix is ``{"index", "line", "time_s", "sigma", "residual_m"}``.
    """
    def fix(i):
        return {"index": int(i), "line": obs.labels[i], "time_s": float(obs.times_s[i]),
                "sigma": float(sigmas[i]), "residual_m": [float(x) for x in residual_m[i]]}

    order = np.argsort(-np.asarray(sigmas))[:worst]
    return {"threshold_sigma": float(threshold_sigma), "metric": metric, "flagged": [fix(i) for i in flagged],
            "worst": [fix(i) for i in order], "rejected": [], "refits": 0}


def worst_fixes(outliers: dict | None, count: int = 3) -> str:
    """``"line 37 (312 sigma), line 12 (4.1 sigma)"``: the worst fixes of a fit's outlier list,
    for the verdict line of a fit whose chi^2 or NIS leaves its band
    (:func:`inference.workflows.headline.thrust_headline`; ``""`` when there is no list)."""
    if not outliers:
        return ""
    return ", ".join(f"{f['line']} ({f['sigma']:.3g} sigma)" for f in outliers["worst"][:count])

