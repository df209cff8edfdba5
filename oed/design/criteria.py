"""Design criteria on the posterior covariance of a subset of parameters.

* ``"A"``: trace of the subset's posterior covariance (seed 001, Eq. 7 uses the thrust
  segments' block);
* ``"D"``: log det of the subset's posterior covariance;
* ``"variance"``: the posterior variance of one parameter (seed 001, Section IV.C).

The functions work on an information matrix ``F`` (posterior precision) given in scaled
coordinates ``F_s = D F D`` and accept NumPy arrays or CasADi symbols, so the IPOPT
problems and the NumPy checks evaluate the same formula.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from oed.parameters import is_thrust
from oed.scenario import CRITERIA, ScenarioError

__all__ = ["CRITERIA", "criterion_indices", "criterion_value", "criterion_from_covariance"]


def criterion_indices(names: list[str], criterion: str, parameters=None) -> list[int]:
    """Indices of the parameters the criterion covers (default: all thrust segments)."""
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


def criterion_value(F_scaled, scale, idx: list[int], criterion: str):
    """Criterion of ``C = D F_s^-1 D`` restricted to ``idx``.

    Args:
        F_scaled: scaled information matrix ``D F D`` (p x p), NumPy or CasADi.
        scale: the diagonal of D (length p).
        idx: parameter indices of the subset.
        criterion: ``"A"``, ``"D"`` or ``"variance"``.
    """
    p = len(scale)
    E = np.zeros((p, len(idx)))
    for j, i in enumerate(idx):
        E[i, j] = scale[i]
    if isinstance(F_scaled, np.ndarray):
        X = np.linalg.solve(F_scaled, E)
        S = E.T @ X
        if criterion == "D":
            sign, logdet = np.linalg.slogdet(S)
            return logdet if sign > 0 else np.inf
        return float(np.trace(S))
    X = ca.solve(F_scaled, ca.DM(E))
    S = ca.mtimes(ca.DM(E).T, X)
    if criterion == "D":
        return ca.log(ca.det(S))
    return ca.trace(S)


def criterion_from_covariance(cov: np.ndarray, idx: list[int], criterion: str) -> float:
    """The same criterion evaluated on an (unscaled) covariance matrix."""
    S = cov[np.ix_(idx, idx)]
    if criterion == "D":
        return float(np.linalg.slogdet(S)[1])
    return float(np.trace(S))
