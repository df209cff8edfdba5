"""Low-fidelity dynamics of seed 000 (Eq. 9) and the fixed-step integrator step.

Seed 000 writes the model in the Earth-fixed frame,

    a = g(r) + a_p u - a_d v_hat - 2 Omega x v - Omega x (Omega x r) + n(t)     (Eq. 9)

We integrate the same model in the inertial frame (GCRF, :mod:`oed.frames`),
where the Coriolis and centrifugal terms vanish:

    r'' = M(t)^T g(M(t) r) + a_k S_hat - a_d v_rel/|v_rel| + [R_hat S_hat W_hat] n_rsw(t)

* ``g``: JGM-3 truncated at degree/order N (default 30), evaluated Earth-fixed through
  the constant-rate rotation ``M(t) = A R3(omega t) B (I + t[q]x)``
  (:class:`frames.EarthRotation`);
* drag of constant magnitude ``a_d`` opposite the Earth-relative velocity
  ``v_rel = v - omega_E x r`` (the atmosphere co-rotates, seed 000 Section 4);
* thrust of magnitude ``a_k`` (one parameter per thrust segment, known on/off times)
  along ``S_hat = h_hat x r_hat``, ``h = r x v`` inertial (seed 000 Eq. 11);
* process noise ``n_rsw`` given in RSW (radial, along-track, cross-track) and rotated to
  the inertial frame with the current state (seed 000 Section 5).

Each term is a plain function ``(r, v, ...) -> acceleration`` (m/s^2, inertial) on CasADi
expressions; :func:`rk_step_function` sums them into one explicit Runge-Kutta step.

**Split gravity (the speed lever).** The degree-3..N terms of the field ("rest", ~18k
operations at N = 30) are > 95 % of the cost of a stage but only ~3e-5 of the
acceleration.  The point-mass + J2 part is evaluated at every Runge-Kutta stage; the rest,
with ``gravity_mode="gauss2"`` (default), only at the two Gauss-Legendre points
``t + (1/2 -+ sqrt(3)/6) h`` of each step, and is taken linear in time in between.  The
positions at the two points are predicted by one classical RK4 leg each of the point-mass
+ J2 dynamics (the second leg adds the rest found at the first point), ~1 % of the cost.
The linear interpolant through the Gauss points reproduces the velocity and the position
increments of a forcing that is cubic in time, so the quadrature is fourth order; with
the 12-stage DOP853 tableau a step costs 38k operations at N = 30 instead of ~230k
with the full field at every stage.  Measured over 16 h at degree 30 against brahe's RKN12(10): 0.014 m at
h = 60 s, 0.061 m at 90 s, 0.28 m at 120 s (full field at every stage: 0.006 m at 120 s).
``"mid"`` holds one mid-step evaluation constant (second order; 4 m at 60 s) and
``"stages"`` evaluates the full field at every stage (the textbook scheme).
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from inference.dynamics.gravity import _check_degree, sh_acceleration_sx
from oed.constants import OMEGA_EARTH_RAD_S, UM_S2
from oed.frames import rsw_basis_sx, to_ecef_sx, to_eci_sx

__all__ = [
    "GRAVITY_MODES",
    "accel_gravity_eci",
    "accel_drag",
    "accel_thrust",
    "accel_noise",
    "omega_earth_eci",
    "METHODS",
    "rk_step_function",
]

GRAVITY_MODES = ("gauss2", "mid", "stages")
METHODS = ("rk4", "dp5", "dop853")


FRAME_SIZE = 21
"""Length of :attr:`frames.EarthRotation.frame_vector`, the ``frame`` input."""


def _frame(frame):
    """Split ``[A (row-major 9), B (row-major 9), q (3)]`` into 3x3, 3x3, 3-vector."""
    A = ca.reshape(frame[0:9], 3, 3).T
    B = ca.reshape(frame[9:18], 3, 3).T
    return A, B, frame[18:21]


def omega_earth_eci(B):
    """Earth's angular velocity in the inertial frame: ``OMEGA_EARTH * B^T e_z`` (rad/s)."""
    return OMEGA_EARTH_RAD_S * B[2, :].T


def accel_gravity_eci(r, t, A, B, q, degree: int, part: str = "all", min_degree: int = 0):
    """Gravity ``M(t)^T g(M(t) r)`` in the inertial frame (m/s^2); ``g`` of Eq. 9.

    Args:
        r: inertial position (m), 3-vector expression.
        t: time since the scenario epoch (s).
        A, B, q: the Earth-rotation factors of :class:`frames.EarthRotation`.
        degree: truncation degree = order N.
        part: ``"all"``, ``"central_j2"`` or ``"rest"`` (see :mod:`inference.dynamics.gravity`).
        min_degree: keep only the terms of degree >= ``min_degree``.
    """
    r_ecef = to_ecef_sx(A, t, B, q, r, OMEGA_EARTH_RAD_S)
    return to_eci_sx(A, t, B, q, sh_acceleration_sx(r_ecef, degree, part, min_degree), OMEGA_EARTH_RAD_S)


def accel_drag(r, v, omega_eci, drag_m_s2):
    """Constant-magnitude drag ``-a_d v_rel/|v_rel|``, ``v_rel = v - omega x r`` (Eq. 9).

    Args:
        r, v: inertial position (m) and velocity (m/s).
        omega_eci: Earth's angular velocity in the inertial frame (rad/s).
        drag_m_s2: drag magnitude a_d (m/s^2).
    """
    v_rel = v - ca.cross(omega_eci, r)
    return -drag_m_s2 * v_rel / ca.norm_2(v_rel)


def accel_thrust(r, v, thrust_m_s2):
    """Along-track thrust ``a_k (h_hat x r_hat)`` (seed 000 Eq. 11), m/s^2.

    Args:
        r, v: inertial position (m) and velocity (m/s).
        thrust_m_s2: thrust magnitude (m/s^2), zero when the thruster is off.
    """
    _, S, _ = rsw_basis_sx(r, v)
    return thrust_m_s2 * S


def accel_noise(r, v, noise_rsw_m_s2):
    """Process noise ``n(t)`` of Eq. 9 given in RSW, rotated to the inertial frame (m/s^2)."""
    R, S, W = rsw_basis_sx(r, v)
    return noise_rsw_m_s2[0] * R + noise_rsw_m_s2[1] * S + noise_rsw_m_s2[2] * W


def _small_accels(r, v, omega_eci, drag_m_s2, thrust_m_s2, noise_rsw_m_s2):
    """Drag + thrust + noise, sharing one RSW basis."""
    R, S, W = rsw_basis_sx(r, v)
    return (accel_drag(r, v, omega_eci, drag_m_s2) + thrust_m_s2 * S
            + noise_rsw_m_s2[0] * R + noise_rsw_m_s2[1] * S + noise_rsw_m_s2[2] * W)


def _rk4_leg(accel, r, v, t, s, extra, a_first=None):
    """One classical RK4 step of ``r'' = accel(r, t) + extra`` over ``s`` seconds."""
    a1 = (accel(r, t) if a_first is None else a_first) + extra
    r2, v2 = r + 0.5 * s * v, v + 0.5 * s * a1
    a2 = accel(r2, t + 0.5 * s) + extra
    r3, v3 = r + 0.5 * s * v2, v + 0.5 * s * a2
    a3 = accel(r3, t + 0.5 * s) + extra
    r4, v4 = r + s * v3, v + s * a3
    a4 = accel(r4, t + s) + extra
    r_new = r + (s / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4)
    v_new = v + (s / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return r_new, v_new


def _tableau(method: str):
    """Butcher tableau ``(A, b, c)`` of an explicit Runge-Kutta method."""
    if method == "rk4":
        A = np.array([[0, 0, 0, 0], [0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 1.0, 0]])
        return A, np.array([1, 2, 2, 1]) / 6.0, np.array([0, 0.5, 0.5, 1.0])
    if method == "dp5":  # Dormand-Prince 5(4), 5th-order solution (6 stages)
        from scipy.integrate._ivp.rk import RK45

        return np.asarray(RK45.A), np.asarray(RK45.B), np.asarray(RK45.C)
    if method == "dop853":  # Dormand-Prince 8(5,3), 8th-order solution (12 stages)
        from scipy.integrate._ivp import dop853_coefficients as d

        n = d.N_STAGES
        return np.asarray(d.A[:n, :n]), np.asarray(d.B), np.asarray(d.C[:n])
    raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")


GAUSS_DEGREE = None
"""In ``gauss2`` mode, the degrees 3..gauss_degree go to the two Gauss points and the
degrees above once per step at the mid-step; ``None`` (default) = all degrees at both
points.  Holding the high degrees at the mid-step is not accurate enough: with
gauss_degree = 10 (6) the 16-h error against brahe grows from 0.017 m to 1.6 m (2.9 m)
at 60 s steps, for a 1.5x speed-up (the first moment of the held forcing is wrong by
``h^3 d'/12`` per step, and d' is large for the high degrees)."""


def _gauss_tag(gravity_mode: str, gauss_degree, degree: int) -> str:
    if gravity_mode != "gauss2" or gauss_degree is None or gauss_degree >= degree:
        return ""
    return str(int(gauss_degree))


def rk_combine(f, x, h, Ab, bb, cb):
    """One explicit Runge-Kutta step ``x + h sum_i b_i k_i`` of ``x' = f(x, c)`` with the
    Butcher tableau ``(Ab, bb, cb)`` (``c`` is the stage's fraction of the step); zero
    tableau entries add no terms to the expression."""
    ks = []
    for i in range(len(bb)):
        xi = x
        for j in range(i):
            if Ab[i, j] != 0.0:
                xi = xi + (h * float(Ab[i, j])) * ks[j]
        ks.append(f(xi, float(cb[i])))
    incr = 0
    for i in range(len(bb)):
        if bb[i] != 0.0:
            incr = incr + float(bb[i]) * ks[i]
    return x + h * incr


@lru_cache(maxsize=None)
def rk_step_function(degree: int = 30, method: str = "dop853", gravity_mode: str = "gauss2",
                     gauss_degree: int | None = GAUSS_DEGREE) -> ca.Function:
    """One fixed explicit Runge-Kutta step of the Eq. 9 dynamics as an SX ``casadi.Function``.

    Signature ``(x, h_s, t_s, thrust_um_s2, drag_um_s2, noise_rsw_um_s2, frame) -> x_next``:

    Args (of the returned function):
        x: inertial state ``[r (m), v (m/s)]`` at ``t_s``.
        h_s: step length (s).
        t_s: step start time since the epoch (s).
        thrust_um_s2: thrust magnitude over the step (um/s^2; 0 when off).
        drag_um_s2: drag magnitude a_d (um/s^2).
        noise_rsw_um_s2: process noise (R, S, W) held constant over the step (um/s^2).
        frame: :attr:`frames.EarthRotation.frame_vector` (21).

    Args:
        degree: gravity truncation degree = order N (0..70).
        method: ``"rk4"`` (classical, 4 stages), ``"dp5"`` (Dormand-Prince 5th order,
            6 stages) or ``"dop853"`` (Dormand-Prince 8th order, 12 stages; scipy's
            tableau).
        gravity_mode: how the non-(central + J2) part of the field enters, see the
            module docstring: ``"gauss2"`` (two evaluations per step at the Gauss points,
            linear in time between them), ``"mid"`` (one, held constant) or
            ``"stages"`` (full field at every stage).
        gauss_degree: in ``gauss2`` mode, the highest degree evaluated at both Gauss
            points; the degrees above it are evaluated once, at the mid-step.  ``None``
            (default): all degrees, see :data:`GAUSS_DEGREE`.
    """
    degree = _check_degree(degree)
    if method not in METHODS:
        raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    if gravity_mode not in GRAVITY_MODES:
        raise ValueError(f"gravity_mode: expected one of {', '.join(GRAVITY_MODES)}, got {gravity_mode!r}")
    Ab, bb, cb = _tableau(method)
    x = ca.SX.sym("x", 6)
    h = ca.SX.sym("h_s")
    t = ca.SX.sym("t_s")
    thr = ca.SX.sym("thrust_um_s2")
    drag = ca.SX.sym("drag_um_s2")
    noise = ca.SX.sym("noise_rsw_um_s2", 3)
    frame = ca.SX.sym("frame", FRAME_SIZE)
    A, B, q = _frame(frame)
    omega = omega_earth_eci(B)
    thr_m, drag_m, noise_m = thr * UM_S2, drag * UM_S2, noise * UM_S2
    r0, v0 = x[0:3], x[3:6]

    if gravity_mode == "stages" or degree <= 2:
        def grav(r, tt, s):
            return accel_gravity_eci(r, tt, A, B, q, degree, "all")
    else:
        a_cj2 = accel_gravity_eci(r0, t, A, B, q, degree, "central_j2")

        def cj2(r, tt):
            return accel_gravity_eci(r, tt, A, B, q, degree, "central_j2")

        if gravity_mode == "mid":
            nodes, low_deg = [0.5], degree
        else:
            nodes = [0.5 - np.sqrt(3.0) / 6.0, 0.5 + np.sqrt(3.0) / 6.0]
            low_deg = degree if gauss_degree is None else min(degree, max(2, int(gauss_degree)))
        # positions at the nodes: one RK4 step per leg of the point-mass + J2 (+ the rest
        # found at the previous node) dynamics; ~1 % of the cost of one "rest" evaluation
        rest = []
        high = 0.0
        rr, vv, c_prev, extra = r0, v0, 0.0, 0.0
        for c in nodes:
            rr, vv = _rk4_leg(cj2, rr, vv, t + c_prev * h, (c - c_prev) * h, extra,
                              a_first=a_cj2 if c_prev == 0.0 else None)
            rest.append(accel_gravity_eci(rr, t + c * h, A, B, q, low_deg, "rest"))
            if low_deg < degree and c == nodes[0]:  # small high degrees: once per step
                high = accel_gravity_eci(rr, t + c * h, A, B, q, degree, "rest", low_deg + 1)
            c_prev, extra = c, rest[-1] + high

        def grav(r, tt, c):
            if len(rest) == 1:
                d = rest[0]
            else:  # linear through the two Gauss points: exact quadrature to O(h^4)
                d = rest[0] + (rest[1] - rest[0]) * ((c - nodes[0]) / (nodes[1] - nodes[0]))
            return accel_gravity_eci(r, tt, A, B, q, degree, "central_j2") + d + high

    def f(xx, c):
        r, v = xx[0:3], xx[3:6]
        return ca.vertcat(v, grav(r, t + c * h, c) + _small_accels(r, v, omega, drag_m, thr_m, noise_m))

    x_next = rk_combine(f, x, h, Ab, bb, cb)
    return ca.Function(
        f"rk_{method}_{gravity_mode}{_gauss_tag(gravity_mode, gauss_degree, degree)}_{degree}",
        [x, h, t, thr, drag, noise, frame],
        [x_next],
        ["x", "h_s", "t_s", "thrust_um_s2", "drag_um_s2", "noise_rsw_um_s2", "frame"],
        ["x_next"],
        {"cse": True},
    )
