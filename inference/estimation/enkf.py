"""The ensemble Kalman update of seed 000 (Algorithm 1, Eqs. 7-8) as pure array functions.

Members are the rows of arrays: the prior ensemble ``Psi`` is ``(N, p)`` and the simulated
measurement vectors ``Lam`` are ``(N, d)`` with ``Lam[i] = f(Psi[i]) + nu_i`` (seed 000,
Eq. 5, perturbed observations).  The update

    K      = Sigma_{psi,lambda} Sigma_lambda^-1                        (seed 000, Eq. 8)
    Psi_i+ = Psi_i - K (Lam_i - lambda*)                               (seed 000, Eq. 7)

never forms ``Sigma_lambda^-1``: the gain is obtained by a Cholesky solve on the ``d x d``
sample covariance (``method="cholesky"``, Algorithm 1 as written) or, when ``d`` is large
or ``N <= d`` makes the sample covariance singular, by the equivalent formulation with the
known measurement-noise covariance ``R = sigma^2 I`` and a thin SVD of the ``N x d``
anomaly matrix of the noise-free predictions (``method="svd"``, Woodbury identity).

Nothing here knows about orbits: :mod:`inference.estimation.ensemble` builds ``Psi`` and ``Lam``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.special
from threadpoolctl import threadpool_limits

from oed.results import plain

__all__ = [
    "chi2_interval",
    "QUANTILE_LEVELS",
    "sample_covariances",
    "kalman_gain",
    "enkf_update",
    "perturb",
    "summarize",
    "EnsembleSummary",
    "nis",
    "NISResult",
]

QUANTILE_LEVELS = (0.025, 0.16, 0.5, 0.84, 0.975)
"""Posterior quantiles reported by :func:`summarize` (2.5, 16, 50, 84, 97.5 %)."""


def _as_ensemble(a, name: str) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.ndim != 2:
        raise ValueError(f"{name}: expected a 2-D array (members as rows), got shape {arr.shape}")
    if arr.shape[0] < 2:
        raise ValueError(f"{name}: an ensemble needs at least 2 members, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ValueError(f"{name}: non-finite value at member {bad[0]}, column {bad[1]}")
    return arr


def _check_pair(Psi, Lam) -> tuple[np.ndarray, np.ndarray]:
    Psi = _as_ensemble(Psi, "Psi")
    Lam = _as_ensemble(Lam, "Lam")
    if Psi.shape[0] != Lam.shape[0]:
        raise ValueError(
            f"Psi and Lam: member counts differ ({Psi.shape[0]} parameter rows, {Lam.shape[0]} measurement rows)"
        )
    return Psi, Lam


def _anomalies(a: np.ndarray) -> np.ndarray:
    return (a - a.mean(axis=0)) / np.sqrt(a.shape[0] - 1.0)


def sample_covariances(Psi, Lam) -> tuple[np.ndarray, np.ndarray]:
    """Sample cross-covariance and measurement covariance of Algorithm 1, line 7 (seed 000).

    Args:
        Psi: ``(N, p)`` parameter ensemble, members as rows (units of each parameter).
        Lam: ``(N, d)`` simulated measurement vectors, members as rows (m).

    Returns:
        ``(Sigma_psi_lambda (p, d), Sigma_lambda (d, d))``, unbiased (``N - 1``) estimates.
    """
    Psi, Lam = _check_pair(Psi, Lam)
    A = _anomalies(Psi)
    B = _anomalies(Lam)
    return A.T @ B, B.T @ B


def kalman_gain(Psi, Lam, *, noise_sigma_m: float | None = None, predicted=None,
                method: str = "auto") -> np.ndarray:
    """Ensemble estimate of the Kalman gain ``K = Sigma_psi,lambda Sigma_lambda^-1``
    (seed 000, Eq. 8; Algorithm 1, line 8) without an explicit inverse.

    Args:
        Psi: ``(N, p)`` parameter ensemble.
        Lam: ``(N, d)`` perturbed simulated measurements ``f(Psi_i) + nu_i`` (m).
        noise_sigma_m: 1-sigma of the i.i.d. measurement noise (m); needed by ``"svd"``.
        predicted: ``(N, d)`` noise-free predictions ``f(Psi_i)`` (m) for ``"svd"``; if
            ``None``, ``Lam`` is used (the perturbations then count twice in
            ``Sigma_lambda``, so give it when you have it).
        method: ``"cholesky"`` solves with the Cholesky factor of the sample
            ``Sigma_lambda`` (exactly Algorithm 1); ``"svd"`` uses
            ``Sigma_lambda = C_f + sigma^2 I`` with ``C_f`` the sample covariance of
            ``predicted`` and applies its inverse through a thin SVD of the ``N x d``
            anomaly matrix (Woodbury), which stays well posed for ``d >= N``; ``"auto"``
            picks ``"cholesky"`` when ``N > d`` and ``"svd"`` otherwise (needs
            ``noise_sigma_m``).

    Returns:
        ``K`` of shape ``(p, d)``.
    """
    Psi, Lam = _check_pair(Psi, Lam)
    N, d = Lam.shape
    if method == "auto":
        method = "cholesky" if N > d or noise_sigma_m is None else "svd"
    # one BLAS thread: these factorisations are small (N x d), and OpenBLAS's threads synchronise by
    # spinning, so with another process on the second core a 1000 x 100 SVD took 1.7 s instead of 17 ms
    with threadpool_limits(1, user_api="blas"):
        return _kalman_gain(Psi, Lam, N, d, noise_sigma_m, predicted, method)


def _kalman_gain(Psi, Lam, N: int, d: int, noise_sigma_m, predicted, method: str) -> np.ndarray:
    A = _anomalies(Psi)
    if method == "cholesky":
        B = _anomalies(Lam)
        S = B.T @ B
        C = A.T @ B  # (p, d)
        # scale to unit diagonal for conditioning: S = D Sn D
        dscale = np.sqrt(np.diag(S))
        if np.any(dscale <= 0):
            j = int(np.argmin(dscale))
            raise ValueError(f"Lam: measurement component {j} has zero ensemble variance; "
                             "add measurement noise or use method='svd' with noise_sigma_m")
        Sn = S / np.outer(dscale, dscale)
        try:
            cf = scipy.linalg.cho_factor(Sn, lower=True, check_finite=False)
        except np.linalg.LinAlgError:
            raise ValueError(
                f"Lam: the sample measurement covariance ({d} x {d}) from {N} members is singular; "
                "use more members than measurements or method='svd' with noise_sigma_m"
            ) from None
        # K = C S^-1 = C D^-1 Sn^-1 D^-1  ->  K^T = D^-1 Sn^-1 D^-1 C^T
        Kt = scipy.linalg.cho_solve(cf, (C / dscale).T, check_finite=False) / dscale[:, None]
        return Kt.T
    if method == "svd":
        if noise_sigma_m is None or not noise_sigma_m > 0:
            raise ValueError(f"noise_sigma_m: method='svd' needs a positive noise sigma in m, got {plain(noise_sigma_m)}")
        F = Lam if predicted is None else _as_ensemble(predicted, "predicted")
        if F.shape != Lam.shape:
            raise ValueError(f"predicted: expected shape {Lam.shape} like Lam, got {F.shape}")
        s2 = float(noise_sigma_m) ** 2
        B = _anomalies(F)  # (N, d), C_f = B^T B
        C = A.T @ B  # (p, d): Sigma_psi,f ; the noise is independent of Psi
        # S^-1 = (B^T B + s2 I)^-1 = (I - V diag(w^2/(w^2+s2)) V^T) / s2, B = U diag(w) V^T
        _, w, Vt = np.linalg.svd(B, full_matrices=False)
        CV = C @ Vt.T  # (p, r)
        return (C - (CV * (w**2 / (w**2 + s2))) @ Vt) / s2
    raise ValueError(f"method: expected 'auto', 'cholesky' or 'svd', got {method!r}")


def perturb(predicted, noise_sigma_m: float, rng: np.random.Generator) -> np.ndarray:
    """Perturbed observations ``Lam_i = f(Psi_i) + nu_i`` with ``nu ~ N(0, sigma^2 I)``
    (seed 000, Eqs. 5-6; Algorithm 1, line 6).

    Args:
        predicted: ``(N, d)`` noise-free predictions (m).
        noise_sigma_m: 1-sigma per component (m).
        rng: NumPy generator (seeded by the caller).
    """
    F = np.asarray(predicted, dtype=float)
    if not noise_sigma_m > 0:
        raise ValueError(f"noise_sigma_m: expected a positive sigma in m, got {plain(noise_sigma_m)}")
    return F + rng.normal(0.0, float(noise_sigma_m), size=F.shape)


def enkf_update(Psi, Lam, observed, *, noise_sigma_m: float | None = None, predicted=None,
                method: str = "auto") -> np.ndarray:
    """Posterior ensemble by the ensemble Kalman update (seed 000, Algorithm 1, Eq. 7):
    ``Psi_i+ = Psi_i - K (Lam_i - lambda*)``.

    Args:
        Psi: ``(N, p)`` prior ensemble (rows are members).
        Lam: ``(N, d)`` perturbed simulated measurements ``f(Psi_i) + nu_i`` (m).
        observed: ``(d,)`` observed measurement vector ``lambda*`` (m), in the same order
            as the columns of ``Lam`` (seed 000 Eq. 3: all x, then all y, then all z).
        noise_sigma_m, predicted, method: see :func:`kalman_gain`.

    Returns:
        ``(N, p)`` posterior ensemble; the inputs are not modified.
    """
    Psi, Lam = _check_pair(Psi, Lam)
    obs = np.asarray(observed, dtype=float).reshape(-1)
    if obs.size != Lam.shape[1]:
        raise ValueError(f"observed: expected {Lam.shape[1]} values to match Lam's columns, got {obs.size}")
    K = kalman_gain(Psi, Lam, noise_sigma_m=noise_sigma_m, predicted=predicted, method=method)
    return Psi - (Lam - obs) @ K.T


@dataclass(frozen=True)
class EnsembleSummary:
    """Moments and quantiles of an ensemble (members as rows)."""

    mean: np.ndarray
    sigma: np.ndarray
    covariance: np.ndarray
    correlation: np.ndarray
    quantile_levels: tuple[float, ...]
    quantiles: np.ndarray  # (len(levels), p)


def summarize(Psi, levels=QUANTILE_LEVELS) -> EnsembleSummary:
    """Posterior summaries: mean, 1-sigma (``N - 1``), covariance, correlation and the
    quantiles ``levels`` of each parameter's marginal.

    Args:
        Psi: ``(N, p)`` ensemble.
        levels: quantile levels in ``(0, 1)``.
    """
    Psi = _as_ensemble(Psi, "Psi")
    cov = np.atleast_2d(np.cov(Psi, rowvar=False))
    sigma = np.sqrt(np.diag(cov))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sigma, sigma)
    corr[~np.isfinite(corr)] = 0.0
    np.fill_diagonal(corr, 1.0)
    lv = tuple(float(x) for x in levels)
    q = np.quantile(Psi, lv, axis=0)
    return EnsembleSummary(Psi.mean(axis=0), sigma, cov, corr, lv, q)


@dataclass(frozen=True)
class NISResult:
    """Normalised innovation squared ``r^T S^-1 r`` with its chi-square(d) acceptance
    interval at ``confidence`` (two-sided)."""

    value: float
    dof: int
    lower: float
    upper: float
    confidence: float
    raw: float
    members: int

    @property
    def consistent(self) -> bool:
        return bool(self.lower <= self.value <= self.upper)

    def to_dict(self) -> dict:
        return {"value": self.value, "raw": self.raw, "dof": self.dof, "expected": float(self.dof),
                "lower": self.lower, "upper": self.upper, "confidence": self.confidence,
                "members": self.members, "consistent": self.consistent}


def nis(Lam, observed, *, confidence: float = 0.95) -> NISResult:
    """Consistency diagnostic: normalised innovation squared of the ensemble-mean
    prediction, ``r = lambda* - mean(Lam)``, ``S = cov(Lam)``, ``NIS = r^T S^-1 r``.

    If the prior, the forward model and the noise describe the data, ``r ~ N(0, S)`` and
    NIS follows chi-square with ``d`` degrees of freedom (expected value ``d``); values far
    above the upper bound flag model error or an overconfident prior, far below an
    overly broad one.

    With ``S`` estimated from ``N`` members, ``E[S^-1] = (N-1)/(N-d-2) Sigma^-1`` and the
    ensemble mean adds ``Sigma/N`` to the innovation covariance, so the reported ``value``
    is the raw ``r^T S^-1 r`` times ``(N-d-2) / ((N-1)(1 + 1/N))`` (expected value ``d``);
    ``raw`` keeps the uncorrected number.

    Args:
        Lam: ``(N, d)`` perturbed simulated measurements (m), ``N > d``.
        observed: ``(d,)`` observed measurement vector (m).
        confidence: probability inside the two-sided chi-square acceptance interval.
    """
    Lam = _as_ensemble(Lam, "Lam")
    obs = np.asarray(observed, dtype=float).reshape(-1)
    N, d = Lam.shape
    if obs.size != d:
        raise ValueError(f"observed: expected {d} values to match Lam's columns, got {obs.size}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence: expected a probability in (0, 1), got {plain(confidence)}")
    B = _anomalies(Lam)
    r = obs - Lam.mean(axis=0)
    S = B.T @ B
    dscale = np.sqrt(np.diag(S))
    try:
        cf = scipy.linalg.cho_factor(S / np.outer(dscale, dscale), lower=True, check_finite=False)
    except np.linalg.LinAlgError:
        raise ValueError(f"Lam: sample covariance ({d} x {d}) from {N} members is singular; NIS needs N > d") from None
    rn = r / dscale
    raw = float(rn @ scipy.linalg.cho_solve(cf, rn, check_finite=False))
    if N - d - 2 <= 0:
        raise ValueError(f"Lam: NIS needs more than d + 2 = {d + 2} members, got {N}")
    value = raw * (N - d - 2) / ((N - 1.0) * (1.0 + 1.0 / N))
    lo, hi = chi2_interval(d, 1.0 - confidence)
    return NISResult(value, int(d), lo, hi, float(confidence), raw, int(N))


def chi2_interval(dof: int, alpha: float = 0.05) -> tuple[float, float]:
    """Central ``1 - alpha`` interval of a chi-square variable with ``dof`` degrees of freedom.

    The one acceptance band of every consistency verdict: the NIS above, a fit's chi^2
    (:func:`inference.estimation.fit.fit_statistics`, divided by dof) and the gap of the
    discrepancy workflow; graded by :func:`inference.estimation.verdicts.chi2_verdict`.

    Args:
        dof: degrees of freedom, >= 1.
        alpha: probability outside the interval, in (0, 1).

    Returns:
        ``(lower, upper)`` = ``chi2.ppf([alpha / 2, 1 - alpha / 2], dof)``.

    Example:
        >>> [round(x, 2) for x in chi2_interval(10)]
        [3.25, 20.48]
    """
    if not (dof >= 1):
        raise ValueError(f"dof: expected at least 1 degree of freedom, got {plain(dof)}")
    if not (0.0 < alpha < 1.0):
        raise ValueError(f"alpha: expected a probability in (0, 1), got {plain(alpha)}")
    # scipy.stats.chi2.ppf, as scipy computes it (scipy.stats takes ~1 s to import)
    lo, hi = 2.0 * scipy.special.gammaincinv(np.asarray(dof, dtype=float) / 2.0,
                                             np.array([alpha / 2.0, 1.0 - alpha / 2.0]))
    return float(lo), float(hi)

