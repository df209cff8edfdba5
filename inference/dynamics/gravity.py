"""Spherical-harmonic gravity of the Earth (JGM-3) as CasADi SX expressions.

The low-fidelity model of seed 000 (Section 4, the ``g(r)`` of Eq. 9) truncates the
JGM-3 field to degree and order 30.  The acceleration is written with the recursion of
Montenbruck & Gill, *Satellite Orbits* (2000), Sec. 3.2.4, Eqs. 3.29-3.33 (the
Cunningham V/W functions), on un-normalised coefficients:

    C_nm = N_nm * Cbar_nm,   N_nm = sqrt((2 - delta_m0) (2n + 1) (n - m)! / (n + m)!)

The factor N_nm is formed exactly from integers and rounded once, so the coefficients
carry no more than one rounding; the recursion is stable to degree 70 and beyond in
double precision (the V_nm and the (n-m+2)(n-m+1) factors stay well inside the double
range, V_70,70 ~ 1e110).

Inputs and outputs are Earth-fixed (ECEF/ITRF): position in m, acceleration in m/s^2.
The acceleration is split in two parts that sum to the full field:

* ``central_j2``: the point mass (n = 0) and the zonal J2 term (n = 2, m = 0), which
  carry ~99.9 % of the perturbation and vary fastest along an orbit that matters;
* ``rest``: every other term up to the requested degree (C22/S22, J3, ..., n = N).

The split lets the integrator evaluate the cheap part at every Runge-Kutta stage and the
expensive part once per step (see :mod:`inference.dynamics.step`).

Example:
    >>> import numpy as np
    >>> from inference.dynamics.gravity import gravity_function
    >>> g = gravity_function(30)
    >>> a = np.array(g([6778137.0, 0.0, 0.0])).ravel()   # m/s^2, ECEF
    >>> bool(8.6 < np.linalg.norm(a) < 8.8)
    True
"""

from __future__ import annotations

from fractions import Fraction
from functools import lru_cache
from math import factorial, sqrt

import casadi as ca
import numpy as np

from oed.constants import GM_EARTH_M3_S2, R_EARTH_M
from oed.results import plain

__all__ = [
    "MAX_DEGREE",
    "DEFAULT_DEGREE",
    "jgm3_coefficients",
    "unnormalised_coefficients",
    "sh_acceleration_sx",
    "gravity_function",
]

MAX_DEGREE = 70
"""Highest degree/order of brahe's bundled JGM-3 model."""

DEFAULT_DEGREE = 30
"""Truncation of the low-fidelity model, seed 000 Section 4."""


def _check_degree(degree, name: str = "degree") -> int:
    if isinstance(degree, bool) or not isinstance(degree, (int, np.integer)):
        raise ValueError(f"{name}: expected an integer degree 0..{MAX_DEGREE}, got {plain(degree)}")
    degree = int(degree)
    if not 0 <= degree <= MAX_DEGREE:
        raise ValueError(f"{name}: expected 0 <= degree <= {MAX_DEGREE} (JGM-3), got {degree}")
    return degree


@lru_cache(maxsize=None)
def jgm3_coefficients(degree: int = MAX_DEGREE) -> tuple[np.ndarray, np.ndarray]:
    """Fully normalised JGM-3 coefficients from brahe's bundled model.

    Args:
        degree: maximum degree N (0..70).

    Returns:
        ``(Cbar, Sbar)``, each ``(N+1, N+1)`` with ``[n, m]`` = coefficient of degree n,
        order m (zero above the diagonal). Read-only arrays.
    """
    degree = _check_degree(degree)
    import brahe

    model = brahe.GravityModel.from_model_type(brahe.GravityModelType.JGM3)
    if abs(model.gm - GM_EARTH_M3_S2) > 1e-3 or abs(model.radius - R_EARTH_M) > 1e-9:
        raise RuntimeError(  # pragma: no cover - guards a changed brahe model
            f"brahe's JGM-3 has GM={model.gm}, R={model.radius}; oed.constants expects "
            f"{GM_EARTH_M3_S2}, {R_EARTH_M}"
        )
    C = np.zeros((degree + 1, degree + 1))
    S = np.zeros((degree + 1, degree + 1))
    for n in range(degree + 1):
        for m in range(n + 1):
            C[n, m] = model.get_c(n, m)
            S[n, m] = model.get_s(n, m)
    C.setflags(write=False)
    S.setflags(write=False)
    return C, S


def _normalisation(n: int, m: int) -> float:
    """N_nm = sqrt((2 - delta_m0)(2n+1)(n-m)!/(n+m)!), formed exactly then rounded once."""
    ratio = Fraction((1 if m == 0 else 2) * (2 * n + 1) * factorial(n - m), factorial(n + m))
    # sqrt of a correctly rounded float: <= 1 ulp from the exact value
    return sqrt(float(ratio))


@lru_cache(maxsize=None)
def unnormalised_coefficients(degree: int = DEFAULT_DEGREE) -> tuple[np.ndarray, np.ndarray]:
    """Un-normalised JGM-3 ``(C, S)``, ``C_nm = N_nm Cbar_nm`` (Montenbruck & Gill Eq. 3.14).

    Args:
        degree: maximum degree N (0..70).
    """
    degree = _check_degree(degree)
    Cb, Sb = jgm3_coefficients(degree)
    C = np.zeros_like(Cb)
    S = np.zeros_like(Sb)
    for n in range(degree + 1):
        for m in range(n + 1):
            N = _normalisation(n, m)
            C[n, m] = N * Cb[n, m]
            S[n, m] = N * Sb[n, m]
    C.setflags(write=False)
    S.setflags(write=False)
    return C, S


_PARTS = ("all", "central_j2", "rest")


def sh_acceleration_sx(r_ecef, degree: int = DEFAULT_DEGREE, part: str = "all", min_degree: int = 0):
    """Spherical-harmonic acceleration in the Earth-fixed frame, symbolically.

    Montenbruck & Gill (2000) Eqs. 3.31-3.33: with the Cunningham functions
    ``V_nm, W_nm`` of ``(R/r)^(n+1) P_nm(sin phi) {cos, sin}(m lambda)``,

        x'' = GM/R^2 sum_nm { -C_n0 V_n+1,1                                   (m = 0)
                             { 1/2 [-C_nm V_n+1,m+1 - S_nm W_n+1,m+1
                             {       + (n-m+2)(n-m+1) (C_nm V_n+1,m-1 + S_nm W_n+1,m-1)]
        (y'' likewise), z'' = GM/R^2 sum_nm (n-m+1)(-C_nm V_n+1,m - S_nm W_n+1,m).

    Args:
        r_ecef: position in the Earth-fixed frame (m), a CasADi SX/MX 3-vector.
        degree: truncation degree = order N (0..70).
        part: ``"all"``, ``"central_j2"`` (terms (0,0) and (2,0) only) or ``"rest"``
            (all terms up to N except those two).
        min_degree: keep only the terms of degree >= ``min_degree`` (0 = all).

    Returns:
        The acceleration (m/s^2, Earth-fixed) as a 3x1 expression of the same type.
    """
    degree = _check_degree(degree)
    if part not in _PARTS:
        raise ValueError(f"part: expected one of {', '.join(_PARTS)}, got {part!r}")
    if isinstance(min_degree, bool) or not isinstance(min_degree, int) or not 0 <= min_degree <= degree:
        raise ValueError(f"min_degree: expected an integer 0..{degree}, got {plain(min_degree)}")
    if part == "central_j2":
        degree = min(degree, 2)
    C, S = unnormalised_coefficients(max(degree, 0))
    R = R_EARTH_M
    x, y, z = r_ecef[0], r_ecef[1], r_ecef[2]
    r2 = x * x + y * y + z * z
    rho = R * R / r2
    x0, y0, z0 = R * x / r2, R * y / r2, R * z / r2

    nmax = degree + 1  # V, W needed to degree N + 1
    V = [[None] * (nmax + 1) for _ in range(nmax + 1)]
    W = [[None] * (nmax + 1) for _ in range(nmax + 1)]
    V[0][0] = R / ca.sqrt(r2)
    W[0][0] = 0.0
    for m in range(nmax + 1):
        if m > 0:  # sectorial, M&G Eq. 3.29
            V[m][m] = (2 * m - 1) * (x0 * V[m - 1][m - 1] - y0 * W[m - 1][m - 1])
            W[m][m] = (2 * m - 1) * (x0 * W[m - 1][m - 1] + y0 * V[m - 1][m - 1])
        if m + 1 <= nmax:  # M&G Eq. 3.30 with V_m-1,m = 0
            V[m + 1][m] = (2 * m + 1) * z0 * V[m][m]
            W[m + 1][m] = (2 * m + 1) * z0 * W[m][m]
        for n in range(m + 2, nmax + 1):
            V[n][m] = ((2 * n - 1) * z0 * V[n - 1][m] - (n + m - 1) * rho * V[n - 2][m]) / (n - m)
            W[n][m] = ((2 * n - 1) * z0 * W[n - 1][m] - (n + m - 1) * rho * W[n - 2][m]) / (n - m)

    def wanted(n: int, m: int) -> bool:
        core = (n, m) in ((0, 0), (2, 0))
        return {"all": True, "central_j2": core, "rest": not core}[part]

    ax = ay = az = 0.0
    # small terms first: descending degree keeps the sum's rounding at the big terms
    for n in range(degree, min_degree - 1, -1):
        for m in range(n, -1, -1):
            c, s = float(C[n, m]), float(S[n, m])
            if not wanted(n, m) or (c == 0.0 and s == 0.0):
                continue
            if m == 0:
                ax = ax - c * V[n + 1][1]
                ay = ay - c * W[n + 1][1]
                az = az - (n + 1) * c * V[n + 1][0]
            else:
                f = (n - m + 2) * (n - m + 1)
                ax = ax + 0.5 * (-c * V[n + 1][m + 1] - s * W[n + 1][m + 1]
                                 + f * (c * V[n + 1][m - 1] + s * W[n + 1][m - 1]))
                ay = ay + 0.5 * (-c * W[n + 1][m + 1] + s * V[n + 1][m + 1]
                                 + f * (-c * W[n + 1][m - 1] + s * V[n + 1][m - 1]))
                az = az + (n - m + 1) * (-c * V[n + 1][m] - s * W[n + 1][m])
    k = GM_EARTH_M3_S2 / (R * R)
    return ca.vertcat(k * ax, k * ay, k * az)


@lru_cache(maxsize=None)
def gravity_function(degree: int = DEFAULT_DEGREE) -> ca.Function:
    """``casadi.Function`` ``a_ecef = g(r_ecef)`` of the degree/order-N JGM-3 field.

    Args:
        degree: truncation degree = order N (0..70); cached per N.

    Returns:
        Function ``gravity_N: r_ecef (3, m) -> a_ecef (3, m/s^2)``, SX-based.

    Example:
        >>> gravity_function(2)([7e6, 0, 0]).shape
        (3, 1)
    """
    degree = _check_degree(degree)
    r = ca.SX.sym("r_ecef", 3)
    return ca.Function(f"gravity_{degree}", [r], [sh_acceleration_sx(r, degree)], ["r_ecef"], ["a_ecef"])
