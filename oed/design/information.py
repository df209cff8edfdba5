"""Posterior covariance of the linear model (seed 001, Eq. 6), the measurement
pseudoinverse (seed 001, Eq. 10) and the design criteria on it (seed 001, Eq. 7).

    Sigma_post = (Sigma_prior^-1 + H^T Sigma_y^-1 H)^-1                       (Eq. 6)
    H^+        = (H^T H)^-1 H^T                                                (Eq. 10)

"No prior information" is a zero prior precision (seed 001, Section IV), which this module
represents directly as an information matrix so that it never inverts an infinite
covariance.

Criteria on the posterior covariance of a subset of parameters:

* ``"A"``: trace of the subset's posterior covariance (seed 001, Eq. 7 uses the thrust
  segments' block);
* ``"D"``: log det of the subset's posterior covariance;
* ``"variance"``: the posterior variance of one parameter (seed 001, Section IV.C).

The optimisers work on an information matrix ``F`` (posterior precision) given in scaled
coordinates ``F_s = D F D``; the subset's covariance block is then ``E^T F_s^-1 E`` with
``E`` the scaled selection matrix (:func:`selection_matrix`).  :func:`block_criterion`
evaluates a criterion on such a block for NumPy arrays and CasADi symbols alike, so the
IPOPT problems and the NumPy checks evaluate the same formula.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from oed.parameters import is_thrust, parameter_group
from oed.results import plain
from oed.scenario import CRITERIA, ScenarioError

__all__ = [
    "prior_information",
    "posterior_covariance",
    "measurement_pseudoinverse",
    "criterion_indices",
    "selection_matrix",
    "block_criterion",
    "criterion_value",
    "criterion_from_covariance",
]


def prior_information(names: list[str], position_sigma_m=None, velocity_sigma_m_s=None,
                      acceleration_sigma_um_s2=None, drag_sigma_um_s2=None) -> np.ndarray:
    """Diagonal prior precision of seed 001 Eq. 8; a group given as ``None`` has zero
    precision (no prior information)."""
    diag = []
    for p in names:
        group = parameter_group(p)
        if group == "position":
            s = position_sigma_m
        elif group == "velocity":
            s = velocity_sigma_m_s
        elif group == "drag":
            s = drag_sigma_um_s2 if drag_sigma_um_s2 is not None else acceleration_sigma_um_s2
        else:
            s = acceleration_sigma_um_s2
        if s is not None and not s > 0:
            raise ScenarioError(f"prior sigma for {p}: expected a positive number, got {plain(s)}")
        diag.append(0.0 if s is None else 1.0 / s**2)
    return np.diag(diag)


def posterior_covariance(H: np.ndarray, measurement_covariance: np.ndarray | float,
                         prior_info: np.ndarray | None = None) -> np.ndarray:
    """Seed 001, Eq. 6.

    Args:
        H: measurement matrix, (2m, p).
        measurement_covariance: Sigma_y, either a full (2m, 2m) matrix or a scalar
            variance sigma^2 (i.i.d. noise).
        prior_info: Sigma_prior^-1, (p, p); ``None`` = no prior information.

    Returns:
        Posterior covariance (p, p).

    Raises:
        ValueError: if the information matrix is singular (the parameters are not
            observable from these measurements, e.g. no thrust-free phase).
    """
    H = np.asarray(H, dtype=float)
    if np.ndim(measurement_covariance) == 0:
        var = float(measurement_covariance)
        if not var > 0:
            raise ValueError(f"measurement_covariance: expected a positive variance, got {var}")
        info = H.T @ H / var
    else:
        Sy = np.asarray(measurement_covariance, dtype=float)
        if Sy.shape != (H.shape[0], H.shape[0]):
            raise ValueError(f"measurement_covariance: expected shape {(H.shape[0],) * 2}, got {Sy.shape}")
        L = np.linalg.cholesky(Sy)  # raises LinAlgError if not positive definite
        A = np.linalg.solve(L, H)
        info = A.T @ A
    if prior_info is not None:
        info = info + prior_info
    # scale to unit diagonal before inverting: the raw matrix spans ~12 orders of magnitude
    d = np.sqrt(np.clip(np.diag(info), 1e-300, None))
    scaled = info / np.outer(d, d)
    cond = np.linalg.cond(scaled)
    if not np.isfinite(cond) or cond > 1e14:
        raise ValueError(
            f"information matrix is singular (condition number {cond:.3g}): the parameters are not "
            "observable from these measurements (is there a thrust-free phase, and enough measurements?)"
        )
    return np.linalg.inv(scaled) / np.outer(d, d)


def measurement_pseudoinverse(H: np.ndarray) -> np.ndarray:
    """H^+ = (H^T H)^-1 H^T (seed 001, Eq. 10), (p, 2m); columns m.. are along-track."""
    H = np.asarray(H, dtype=float)
    d = np.linalg.norm(H, axis=0)
    Hs = H / d
    return np.linalg.solve(Hs.T @ Hs, Hs.T) / d[:, None]


def criterion_indices(names: list[str], criterion: str, parameters=None) -> list[int]:
    """Indices of the parameters the criterion covers.

    Args:
        names: the design parameters (:func:`oed.parameters.design_parameters` names).
        criterion: one of :data:`oed.scenario.CRITERIA`.
        parameters: names covered (default: all thrust segments; exactly one for ``"variance"``).

    Returns:
        Indices into ``names``.
    """
    if criterion not in CRITERIA:
        raise ScenarioError(f"criterion: expected one of {', '.join(CRITERIA)}, got {criterion!r}")
    if parameters is None:
        if criterion == "variance":
            raise ScenarioError("criterion 'variance' needs exactly one parameter (e.g. --parameters a2)")
        parameters = [p for p in names if is_thrust(p)]
    parameters = list(parameters)
    unknown = [p for p in parameters if p not in names]
    if unknown:
        raise ScenarioError(f"parameters: unknown {', '.join(unknown)} (this scenario has {', '.join(names)})")
    if criterion == "variance" and len(parameters) != 1:
        raise ScenarioError(f"criterion 'variance' takes exactly one parameter, got {parameters}")
    if not parameters:
        raise ScenarioError("parameters: the criterion needs at least one parameter")
    return [names.index(p) for p in parameters]


def selection_matrix(scale, idx: list[int]) -> np.ndarray:
    """``E`` (p, k) with ``E[idx[j], j] = scale[idx[j]]``: ``E^T F_s^-1 E`` is the unscaled
    covariance block of the parameters ``idx`` when ``F_s = D F D``, ``D = diag(scale)``."""
    E = np.zeros((len(scale), len(idx)))
    for j, i in enumerate(idx):
        E[i, j] = scale[i]
    return E


def block_criterion(S, criterion: str):
    """The criterion of a covariance block ``S`` (k, k): log det for ``"D"`` (``inf`` for a
    NumPy block that is not positive definite), the trace otherwise.  NumPy in, float out;
    CasADi in, CasADi expression out."""
    if isinstance(S, np.ndarray):
        if criterion == "D":
            sign, logdet = np.linalg.slogdet(S)
            return float(logdet) if sign > 0 else np.inf
        return float(np.trace(S))
    if criterion == "D":
        return ca.log(ca.det(S))
    return ca.trace(S)


def criterion_value(F_scaled, scale, idx: list[int], criterion: str):
    """Criterion of ``C = D F_s^-1 D`` restricted to ``idx`` (the IPOPT objectives).

    Args:
        F_scaled: scaled information matrix ``D F D`` (p x p), a CasADi symbol.
        scale: the diagonal of D (length p).
        idx: parameter indices of the subset.
        criterion: ``"A"``, ``"D"`` or ``"variance"``.

    Returns:
        The criterion as a CasADi expression.
    """
    E = ca.DM(selection_matrix(scale, idx))
    return block_criterion(ca.mtimes(E.T, ca.solve(F_scaled, E)), criterion)


def criterion_from_covariance(cov: np.ndarray, idx: list[int], criterion: str) -> float:
    """The same criterion evaluated on an (unscaled) covariance matrix."""
    return block_criterion(cov[np.ix_(idx, idx)], criterion)
