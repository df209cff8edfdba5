"""Two-body + J2 motion: the acceleration, a propagator and the times at which the argument of
latitude reaches a value.  Used by the two-point velocity fit of seed 000's prior (Section 6,
:mod:`inference.estimation.priors`), the data gate and the timing of campaign firings
(:mod:`oed.scenario.maneuver`).

The inertial frame's z axis is the Earth's pole; GM, R and J2 are JGM-3's (brahe's bundled
model); integration is SciPy's adaptive 8th-order Runge-Kutta (DOP853).
"""

from __future__ import annotations

import math

import numpy as np

from oed.constants import GM_EARTH_M3_S2, R_EARTH_M

__all__ = ["J2_EARTH", "two_body_j2_acceleration", "propagate_two_body_j2", "arg_latitude_deg",
           "arg_latitude_times_s"]

J2_EARTH = 0.000484169548456 * math.sqrt(5.0)
"""JGM-3 J2 (un-normalised, from brahe's bundled C20 = -4.84169548456e-4)."""




def two_body_j2_acceleration(r_m: np.ndarray) -> np.ndarray:
    """Point-mass plus J2 gravitational acceleration (m/s^2) in an Earth-centred inertial
    frame whose z axis is the Earth's pole.

    Args:
        r_m: ``(..., 3)`` positions, m.
    """
    r = np.asarray(r_m, dtype=float)
    x, y, z = r[..., 0], r[..., 1], r[..., 2]
    r2 = x * x + y * y + z * z
    rn = np.sqrt(r2)
    mu_r3 = GM_EARTH_M3_S2 / (r2 * rn)
    k = 1.5 * J2_EARTH * (R_EARTH_M**2) / r2
    z2 = 5.0 * z * z / r2
    ax = -mu_r3 * x * (1.0 + k * (1.0 - z2))
    ay = -mu_r3 * y * (1.0 + k * (1.0 - z2))
    az = -mu_r3 * z * (1.0 + k * (3.0 - z2))
    return np.stack([ax, ay, az], axis=-1)


def propagate_two_body_j2(states: np.ndarray, dt_s: float, *, rtol: float = 1e-11) -> np.ndarray:
    """Propagate ``(n, 6)`` inertial states (m, m/s) by ``dt_s`` seconds (may be negative)
    under two-body + J2 gravity; returns ``(n, 6)``."""
    from scipy.integrate import solve_ivp  # not at import: the scenario (and the CLI's parser) loads this module

    s0 = np.atleast_2d(np.asarray(states, dtype=float))
    n = s0.shape[0]
    if dt_s == 0.0:
        return s0.copy()

    def rhs(_t, y):
        s = y.reshape(n, 6)
        out = np.empty_like(s)
        out[:, :3] = s[:, 3:]
        out[:, 3:] = two_body_j2_acceleration(s[:, :3])
        return out.reshape(-1)

    sol = solve_ivp(rhs, (0.0, float(dt_s)), s0.reshape(-1), method="DOP853", rtol=rtol, atol=1e-6)
    if not sol.success:  # pragma: no cover - smooth dynamics
        raise RuntimeError(f"two-body + J2 propagation failed: {sol.message}")
    return sol.y[:, -1].reshape(n, 6)


def arg_latitude_deg(states) -> np.ndarray:
    """Osculating argument of latitude (deg in [0, 360)) of ``(..., 6)`` inertial states: the
    angle from the ascending node to the position, in the orbit plane."""
    s = np.asarray(states, dtype=float)
    r, v = s[..., :3], s[..., 3:]
    h = np.cross(r, v)
    h = h / np.linalg.norm(h, axis=-1, keepdims=True)
    node = np.cross(np.array([0.0, 0.0, 1.0]), h)
    node = node / np.linalg.norm(node, axis=-1, keepdims=True)
    y_axis = np.cross(h, node)
    return np.degrees(np.arctan2(np.sum(r * y_axis, axis=-1), np.sum(r * node, axis=-1))) % 360.0


def arg_latitude_times_s(state, u_deg: float, t_end_s: float, *, rtol: float = 1e-10) -> np.ndarray:
    """The times in ``(0, t_end_s]`` at which two-body + J2 motion from ``state`` (at t = 0)
    passes the osculating argument of latitude ``u_deg`` (increasing through it).

    Args:
        state: ``(6,)`` inertial position (m) and velocity (m/s) at t = 0.
        u_deg: the argument of latitude, deg.
        t_end_s: the end of the search, s.

    Returns:
        Increasing times, s.
    """
    from scipy.integrate import solve_ivp

    u0 = math.radians(float(u_deg))

    def rhs(_t, y):
        return np.concatenate([y[3:], two_body_j2_acceleration(y[:3])])

    def crossing(_t, y):  # sin(u - u0): rises through zero at u = u0
        return math.sin(math.radians(float(arg_latitude_deg(y))) - u0)

    crossing.direction = 1.0
    sol = solve_ivp(rhs, (0.0, float(t_end_s)), np.asarray(state, dtype=float), method="DOP853", rtol=rtol,
                    atol=1e-6, events=crossing)
    if not sol.success:  # pragma: no cover - smooth dynamics
        raise RuntimeError(f"two-body + J2 propagation failed: {sol.message}")
    return np.asarray(sol.t_events[0], dtype=float)
