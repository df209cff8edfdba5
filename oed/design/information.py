"""Posterior covariance of the linear model (seed 001, Eq. 6) and the measurement
pseudoinverse (seed 001, Eq. 10).

    Sigma_post = (Sigma_prior^-1 + H^T Sigma_y^-1 H)^-1                       (Eq. 6)
    H^+        = (H^T H)^-1 H^T                                                (Eq. 10)

"No prior information" is a zero prior precision (seed 001, Section IV), which this module
represents directly as an information matrix so that it never inverts an infinite
covariance.
"""

from __future__ import annotations

import numpy as np

from oed.design.linear_model import measurement_matrix
from oed.parameters import parameter_group
from oed.scenario import Scenario, ScenarioError

__all__ = [
    "prior_information",
    "measurement_weight",
    "posterior_covariance",
    "posterior_sigma",
    "measurement_pseudoinverse",
    "scenario_matrices",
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
            raise ScenarioError(f"prior sigma for {p}: expected a positive number, got {s!r}")
        diag.append(0.0 if s is None else 1.0 / s**2)
    return np.diag(diag)


def measurement_weight(sigma_m: float, m: int) -> np.ndarray:
    """Sigma_y^-1 for i.i.d. noise, Sigma_y = sigma^2 I_2m (seed 001, Eq. 9)."""
    if not sigma_m > 0:
        raise ScenarioError(f"measurements.sigma_m: expected a positive number, got {sigma_m!r}")
    return np.eye(2 * m) / sigma_m**2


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


def posterior_sigma(cov: np.ndarray) -> np.ndarray:
    return np.sqrt(np.diag(cov))


def measurement_pseudoinverse(H: np.ndarray) -> np.ndarray:
    """H^+ = (H^T H)^-1 H^T (seed 001, Eq. 10), (p, 2m); columns m.. are along-track."""
    H = np.asarray(H, dtype=float)
    d = np.linalg.norm(H, axis=0)
    Hs = H / d
    return np.linalg.solve(Hs.T @ Hs, Hs.T) / d[:, None]


def scenario_matrices(scenario: Scenario, tau_s=None, segments_s=None):
    """H, Sigma_y^-1 scalar variance and prior information for a scenario.

    Returns ``(names, H, variance, prior_info)``.
    """
    man = scenario.maneuver
    tau = scenario.uniform_times_s() if tau_s is None else np.asarray(tau_s, dtype=float)
    seg = man.segments_s if segments_s is None else np.asarray(segments_s, dtype=float)
    names = scenario.design_parameters.names
    H = measurement_matrix(tau, seg, man.duration_s, scenario.orbit.reference_radius_m, man.estimate_drag)
    pr = scenario.prior
    P0 = prior_information(names, pr.position_sigma_m, pr.velocity_sigma_m_s, pr.acceleration_sigma_um_s2,
                           pr.drag_sigma_um_s2)
    return names, H, scenario.measurements.sigma_m**2, P0
