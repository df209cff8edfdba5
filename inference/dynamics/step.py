"""The one fixed-step Runge-Kutta step of the Eq. 9 dynamics (seed 000), with or without
its sensitivities and the candidate effects.

The acceleration is the sum of the registered terms of :mod:`inference.dynamics.forces`
(gravity, drag, thrust, process noise; with ``effects=True`` also every dynamics effect of
:mod:`inference.dynamics.effects`), integrated with an explicit Runge-Kutta tableau
(DOP853 by default) over one step of length h.  The process noise is held over the step.

**Split gravity (the speed lever).**  The degree-3..N terms of the field ("rest", ~18k
operations at N = 30) are > 95 % of the cost of a stage but only ~3e-5 of the
acceleration.  The point-mass + J2 part is evaluated at every stage; the rest, with
``gravity_mode="gauss2"`` (default), only at the two Gauss-Legendre points
``t + (1/2 -+ sqrt(3)/6) h`` of each step, linear in time in between.  The positions at the
two points are predicted by one classical RK4 leg each of the point-mass + J2 dynamics
(the second leg adds the rest found at the first point), ~1 % of the cost.  The linear
interpolant through the Gauss points reproduces the velocity and the position increments
of a forcing that is cubic in time, so the quadrature is fourth order; with the 12-stage
DOP853 tableau a step costs ~38k operations at N = 30 instead of ~230k with the full field
at every stage.  Measured over 16 h at degree 30 against brahe's RKN12(10): 0.013 m at
h = 60 s, 0.06 m at 90 s, 0.28 m at 120 s (full field at every stage: 0.006 m at 120 s).
``"mid"`` holds one mid-step evaluation constant (second order; 4 m at 60 s) and
``"stages"`` evaluates the full field at every stage (the textbook scheme).  (Holding
the high degrees once per step at the mid-step and only the low ones at both Gauss points
is not accurate enough: degrees > 10 held gave 1.6 m over 16 h for a 1.5x speed-up.)
The ``gravity_harmonics`` candidate (degrees N+1..M) is held at the same points.

**Variational step** (``variational=True``).  The step also advances the sensitivity
matrix ``S_k = dx_k/d[x0, p]`` (``p = [drag, a_1..a_n, theta_dynamics]``):

    x_{k+1} = Phi_h(x_k; p, n_k),   S_{k+1} = A_k S_k + [0, B_k],
    A_k = dx_{k+1}/dx_k,  B_k = dx_{k+1}/dp,  G_k = dx_{k+1}/dn_k,

the discrete variational equations, exact for the discrete map except for one
approximation: the held Gauss-point values enter the Jacobians as constants (symbols
substituted after differentiation).  Their gradient is ~1e-6 of the central term's, so
A_k changes by O(1e-6) per step, while differentiating the ~18k-operation recursion would
make the step ~6x more expensive.  ``x_next`` itself is the same map as without
sensitivities: the ensemble and the linearisation integrate one discrete model.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from inference.dynamics.effects import DYNAMICS_EFFECTS, get_effect
from inference.dynamics.forces import (
    CONSTANTS_SIZE,
    ForceContext,
    accel_gravity_eci,
    active_forces,
    frame_factors,
    split_constants,
)
from inference.dynamics.gravity import MAX_DEGREE, _check_degree
from oed.results import plain

__all__ = ["AUX_SIZE", "GRAVITY_MODES", "METHODS", "effect_layout", "rk_step_function", "variational_step_name"]

GRAVITY_MODES = ("gauss2", "mid", "stages")
METHODS = ("rk4", "dp5", "dop853")
AUX_SIZE = 2
"""Length of the ``aux`` input: [T0 (TT Julian centuries since J2000 at the epoch), arc (s)]."""
_CENTURY_S = 86400.0 * 36525.0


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


def _rk_combine(f, x, h, Ab, bb, cb):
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


def _rk4_leg(accel, r, v, t, s, extra):
    """One classical RK4 step of ``r'' = accel(r, t) + extra`` over ``s`` seconds."""
    a1 = accel(r, t) + extra
    r2, v2 = r + 0.5 * s * v, v + 0.5 * s * a1
    a2 = accel(r2, t + 0.5 * s) + extra
    r3, v3 = r + 0.5 * s * v2, v + 0.5 * s * a2
    a3 = accel(r3, t + 0.5 * s) + extra
    r4, v4 = r + s * v3, v + s * a3
    a4 = accel(r4, t + s) + extra
    r_new = r + (s / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4)
    v_new = v + (s / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return r_new, v_new


def effect_layout() -> tuple[list[tuple[str, int, int]], int]:
    """``(name, offset, size)`` of every dynamics effect in ``theta_dynamics`` (registry
    order, :data:`inference.dynamics.effects.DYNAMICS_EFFECTS`) and its total length."""
    out, off = [], 0
    for n in DYNAMICS_EFFECTS:
        q = get_effect(n).n_parameters
        out.append((n, off, q))
        off += q
    return out, off


def _full_step_name(method: str, gravity_mode: str, degree: int, n_segments: int, variational: bool,
                    harmonics_degree: int | None) -> str:
    fx = f"_fx{harmonics_degree}" if harmonics_degree is not None else ""
    return f"rk_{method}_{gravity_mode}_{degree}_{n_segments}{'_var' if variational else ''}{fx}"


def variational_step_name(degree: int, method: str, gravity_mode: str, n_segments: int, *, effects: bool = False,
                          harmonics_degree: int | None = None) -> str:
    """The name :func:`rk_step_function` gives its variational step with these settings (the
    function's name in its compiled library), without building it."""
    degree = _check_degree(degree)
    M = None
    if effects:
        M = min(MAX_DEGREE, degree + 10) if harmonics_degree is None else _check_degree(harmonics_degree,
                                                                                         "harmonics_degree")
    return _full_step_name(method, gravity_mode, degree, n_segments, True, M)


@lru_cache(maxsize=None)
def rk_step_function(degree: int = 30, method: str = "dop853", gravity_mode: str = "gauss2", *,
                     variational: bool = False, effects: bool = False, n_segments: int = 1,
                     harmonics_degree: int | None = None) -> ca.Function:
    """One explicit Runge-Kutta step of the Eq. 9 dynamics as an SX ``casadi.Function``.

    Args:
        degree: gravity truncation degree = order N (0..70).
        method: ``"rk4"`` (4 stages), ``"dp5"`` (Dormand-Prince 5th order, 6 stages) or
            ``"dop853"`` (Dormand-Prince 8th order, 12 stages; scipy's tableau).
        gravity_mode: ``"gauss2"``, ``"mid"`` or ``"stages"`` (module docstring).
        variational: also return the sensitivity step and the Jacobians A, G.
        effects: add every dynamics effect of the registry (each off at zero parameters).
        n_segments: thrust segments (the ``on``/``p`` layout; ``variational`` or ``effects``).
        harmonics_degree: top degree M of the ``gravity_harmonics`` candidate (default
            min(70, N + 10); ``effects`` only).

    Returns:
        With ``variational`` and ``effects`` both off (the ensemble's step, 7 inputs)::

            (x, h_s, t_s, thrust_rsw_um_s2, drag_um_s2, noise_rsw_um_s2, frame) -> x_next

        ``x`` = inertial ``[r (m), v (m/s)]`` at ``t_s`` (s since the epoch), ``h_s`` the
        step (s), ``thrust_rsw_um_s2`` the (R, S, W) thrust vector over the step (the
        magnitude times the planned direction; 0 when off), ``drag_um_s2`` a_d,
        ``noise_rsw_um_s2`` the (R, S, W) noise over the step and ``frame``
        :attr:`oed.frames.EarthRotation.frame_vector` followed by the drag-density shape
        (:data:`inference.dynamics.forces.CONSTANTS_SIZE`, :attr:`OrbitModel.frame
        <inference.dynamics.orbit_model.OrbitModel>`).  Otherwise::

            (x, [s,] h_s, t_s, on, thrust_frame, frac0, frac_rate, fire0, fire_rate,
             since_start, since_end, noise_rsw_um_s2, p, frame, aux) -> x_next [, s_next, A, G]

        with ``on`` (n_segments) the thrust flags of the step, ``thrust_frame`` (9
        n_segments, constant over an arc) the planned direction of each segment and its
        derivatives, segment k's ``[u, du/dp, du/dy]`` (RSW) at ``9 k .. 9 k + 8``
        (:func:`oed.frames.thrust_frame_rsw`, row-major), ``frac0, frac_rate`` the
        active segment's elapsed fraction at the step start and its rate (1/s), ``fire0,
        fire_rate`` the cumulative firing time and its rate, ``since_start, since_end``
        (n_segments) the time since each segment's planned start / end (s),
        ``p = [drag, a_1..a_n (um/s^2), theta_dynamics]`` (:func:`effect_layout`; empty
        without ``effects``), ``aux`` (:data:`AUX_SIZE`) = [T0, arc length (s)];
        ``s`` (6 P, P = 6 + len(p)) the column-major ``dx/d[x0, p]``, ``s_next = A s +
        [0, B]``, ``A`` (36) = dx_next/dx and ``G`` (18) = dx_next/dnoise, column-major.
    """
    degree = _check_degree(degree)
    if method not in METHODS:
        raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    if gravity_mode not in GRAVITY_MODES:
        raise ValueError(f"gravity_mode: expected one of {', '.join(GRAVITY_MODES)}, got {gravity_mode!r}")
    if isinstance(n_segments, bool) or not isinstance(n_segments, int) or n_segments < 1:
        raise ValueError(f"n_segments: expected a positive integer, got {plain(n_segments)}")
    M = degree
    if effects:
        M = min(MAX_DEGREE, degree + 10) if harmonics_degree is None else _check_degree(harmonics_degree,
                                                                                         "harmonics_degree")
        if M <= degree:
            raise ValueError(f"harmonics_degree: expected > degree = {degree}, got {M}")
    full = variational or effects
    ns = n_segments if full else 1
    layout, q_dyn = effect_layout() if effects else ([], 0)
    Ab, bb, cb = _tableau(method)

    x = ca.SX.sym("x", 6)
    h, t = ca.SX.sym("h_s"), ca.SX.sym("t_s")
    noise = ca.SX.sym("noise_rsw_um_s2", 3)
    frame = ca.SX.sym("frame", CONSTANTS_SIZE)
    rotation, shape = split_constants(frame)
    F = frame_factors(rotation)
    if full:
        on = ca.SX.sym("on", ns)
        tframe = ca.SX.sym("thrust_frame", 9 * ns)
        tf = ca.reshape(tframe, 9, ns)
        frac0, frac_rate = ca.SX.sym("frac0"), ca.SX.sym("frac_rate")
        fire0, fire_rate = ca.SX.sym("fire0"), ca.SX.sym("fire_rate")
        pstart, pend = ca.SX.sym("since_start", ns), ca.SX.sym("since_end", ns)
        p = ca.SX.sym("p", 1 + ns + q_dyn)
        aux = ca.SX.sym("aux", AUX_SIZE)
        drag, acc = p[0], p[1:1 + ns]
        thetas = {n: p[1 + ns + off:1 + ns + off + k] for n, off, k in layout}
    else:
        # no segments: the step's thrust vector is the direction of one unit segment
        thrust, drag = ca.SX.sym("thrust_rsw_um_s2", 3), ca.SX.sym("drag_um_s2")
        on, acc, tf, thetas = ca.DM.ones(1), ca.DM.ones(1), thrust, {}
    r0, v0 = x[0:3], x[3:6]

    # the held parts of the field at the nodes (fractions of the step), as symbols: they
    # are replaced by their expressions after differentiation
    split = gravity_mode != "stages" and degree > 2
    nodes = ([0.5 - np.sqrt(3.0) / 6.0, 0.5 + np.sqrt(3.0) / 6.0] if gravity_mode == "gauss2" else [0.5]) \
        if split else []
    held_sym, held_expr = [], []
    rr, vv, c_prev, extra = r0, v0, 0.0, 0.0

    def cj2(r, tt):
        return accel_gravity_eci(r, tt, F, degree, "central_j2")

    for c in nodes:  # one RK4 leg of the point-mass + J2 (+ the rest found so far) to each node
        rr, vv = _rk4_leg(cj2, rr, vv, t + c_prev * h, (c - c_prev) * h, extra)
        rest = accel_gravity_eci(rr, t + c * h, F, degree, "rest")
        held_expr.append(rest)
        held_sym.append(ca.SX.sym(f"g_rest_{len(held_sym)}", 3))
        if effects:
            held_expr.append(accel_gravity_eci(rr, t + c * h, F, M, "rest", degree + 1))
            held_sym.append(ca.SX.sym(f"g_harm_{len(held_sym)}", 3))
        c_prev, extra = c, rest
    per_node = 2 if effects else 1

    def held(k, c):
        """Held part k (0 = rest, 1 = harmonics) at fraction c: linear through the nodes."""
        v = [held_sym[i * per_node + k] for i in range(len(nodes))]
        if len(v) == 1:
            return v[0]
        return v[0] + (v[1] - v[0]) * ((c - nodes[0]) / (nodes[1] - nodes[0]))

    forces = active_forces(effects)
    base_theta = {"gravity": (), "drag": [drag], "thrust": acc, "process_noise": noise}

    def f(xx, c):
        r, v = xx[0:3], xx[3:6]
        tt = t + c * h
        ctx = ForceContext(r=r, v=v, t_s=tt, frame=F, degree=degree, thrust_on=on, thrust_frame=tf,
                           drag_um_s2=drag, drag_shape=shape, segment_accel_um_s2=acc)
        if nodes:
            ctx.gravity_rest_m_s2 = held(0, c)
        if effects:
            ctx.harmonics_m_s2 = held(1, c) if nodes else accel_gravity_eci(r, tt, F, M, "rest", degree + 1)
            ctx.segment_fraction = frac0 + c * h * frac_rate
            ctx.firing_time_s = fire0 + c * h * fire_rate
            ctx.since_start_s, ctx.since_end_s = pstart + c * h, pend + c * h
            ctx.T_tt_centuries, ctx.duration_s = aux[0] + tt / _CENTURY_S, aux[1]
        a = 0
        for term in forces:
            a = a + term.accel(ctx, thetas[term.name] if term.candidate else base_theta[term.name])
        return ca.vertcat(v, a)

    x_next = _rk_combine(f, x, h, Ab, bb, cb)
    outs, out_names = [x_next], ["x_next"]
    s = None
    if variational:
        P = 6 + p.numel()
        s = ca.SX.sym("s", 6 * P)
        Jx = ca.jacobian(x_next, x)
        s_next = ca.mtimes(Jx, ca.reshape(s, 6, P)) + ca.horzcat(ca.SX.zeros(6, 6), ca.jacobian(x_next, p))
        outs += [ca.vec(s_next), ca.vec(Jx), ca.vec(ca.jacobian(x_next, noise))]
        out_names += ["s_next", "A", "G"]
    if held_sym:
        outs = ca.substitute(outs, held_sym, held_expr)
    if full:
        ins = [x] + ([s] if variational else []) + [h, t, on, tframe, frac0, frac_rate, fire0, fire_rate, pstart,
                                                    pend, noise, p, frame, aux]
        in_names = ["x"] + (["s"] if variational else []) + [
            "h_s", "t_s", "on", "thrust_frame", "frac0", "frac_rate", "fire0", "fire_rate", "since_start", "since_end",
            "noise_rsw_um_s2", "p", "frame", "aux"]
        name = _full_step_name(method, gravity_mode, degree, ns, variational, M if effects else None)
    else:
        ins = [x, h, t, thrust, drag, noise, frame]
        in_names = ["x", "h_s", "t_s", "thrust_rsw_um_s2", "drag_um_s2", "noise_rsw_um_s2", "frame"]
        name = f"rk_{method}_{gravity_mode}_{degree}"
    return ca.Function(name, ins, outs, in_names, out_names, {"cse": True})
