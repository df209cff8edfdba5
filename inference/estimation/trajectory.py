"""The fitted trajectory with its covariance, for the CCSDS OEM a flight-dynamics team loads
(:func:`oed.measurements.write_trajectory_oem`).

The covariance of the state at each measurement time is the posterior covariance of the
parameters carried through the state's sensitivities,

    P_x(t_j) = S_j P_psi S_j^T,     S_j = d x(t_j) / d psi   (6 x p),

(the first-order propagation; the modelling error of seed 000 Section 5 is a model of what the
dynamics leave out, not of the fitted trajectory, and is not added).  The Gauss-Newton fits
take ``S`` from the variational equations; the ensemble methods by central differences of the
noise-free trajectory, each parameter stepped by its posterior sigma.
"""

from __future__ import annotations

import numpy as np

__all__ = ["central_sensitivities", "fitted_trajectory", "state_covariance"]


def state_covariance(S, cov) -> np.ndarray:
    """``S_j P S_j^T`` per time: ``S`` ``(m, 6, p)``, ``cov`` ``(p, p)`` -> ``(m, 6, 6)``."""
    S = np.asarray(S, dtype=float)
    P = S @ np.asarray(cov, dtype=float) @ np.swapaxes(S, 1, 2)
    return 0.5 * (P + np.swapaxes(P, 1, 2))


def central_sensitivities(states_at, psi, steps) -> np.ndarray:
    """``d x / d psi`` by central differences.

    Args:
        states_at: ``psi -> (m, 6)`` states at the measurement times.
        psi: ``(p,)`` where to differentiate.
        steps: ``(p,)`` step per parameter (0: a fixed parameter, zero column).

    Returns:
        ``(m, 6, p)`` sensitivities.
    """
    psi = np.asarray(psi, dtype=float)
    cols = []
    for j, h in enumerate(np.asarray(steps, dtype=float)):
        if h == 0:
            cols.append(np.zeros_like(states_at(psi)))
            continue
        e = np.zeros_like(psi)
        e[j] = h
        cols.append((states_at(psi + e) - states_at(psi - e)) / (2.0 * h))
    return np.stack(cols, axis=-1)


def fitted_trajectory(times_s, states, S, cov) -> dict:
    """The ``Posterior.trajectory`` record: ``times_s`` (m,), ``states`` (m, 6) and
    ``covariance`` (m, 6, 6) (:func:`state_covariance`)."""
    return {"times_s": np.asarray(times_s, dtype=float), "states": np.asarray(states, dtype=float),
            "covariance": state_covariance(S, cov)}
