"""Trajectory and Jacobians of the measured positions (seed 000 Eqs. 3, 5, 9) with respect
to the base parameters, the candidate-effect parameters and the process noise.

**Model.**  The Eq. 9 dynamics of :mod:`inference.dynamics.step` (JGM-3 to degree N, constant
drag ``a_d`` along the Earth-relative velocity, thrust ``a_k`` along ``S = h_hat x r_hat``,
RSW process noise held over each step) plus the dynamics terms of every registered effect
of :mod:`inference.dynamics.effects` (each off at zero parameters), integrated with an explicit
Runge-Kutta step (DOP853 by default) on the forward model's grid
(:func:`inference.dynamics.propagator.integration_grid`: nodes at every measurement time and thrust
switch, steps <= ``step_s``).  The measurement-model effects (``measurement_bias``) are
added to the predicted positions.

**Forward-mode sensitivities.**  One SX function advances the state and its sensitivity
matrix ``S_k = dx_k/d[x0, p]`` (``p = [drag, a_1..a_n, theta_dynamics]``) by one step,

    x_{k+1} = Phi_h(x_k; p, n_k),   S_{k+1} = A_k S_k + [0, B_k],
    A_k = dx_{k+1}/dx_k,  B_k = dx_{k+1}/dp,  G_k = dx_{k+1}/dn_k,

(the discrete variational equations, exact for the discrete map), and ``mapaccum`` runs it
over the K steps.  The step is compiled once to C (:func:`inference.dynamics.codegen.compile_functions`,
cached on disk; its code does not depend on the grid, the epoch or the scenario apart from
the number of thrust segments) and the loop over steps is a CasADi ``mapaccum`` around it.

**Modelling-error covariance.**  The Gaussian-process noise (Eq. 10, kernels
``scenario.inference.gp_scale_um_s2`` / ``gp_length_s``) enters as its average over each
step (as :class:`inference.noise.step_noise.StepNoise` samples it); the covariance of two step
averages of the exponentiated-quadratic kernel is exact in closed form
(:meth:`inference.noise.kernels.AxisKernel.step_average_covariance`).  By the discrete chain rule
``dx_i/dn_k = Phi(t_i, t_{k+1}) G_k`` with ``Phi`` the product of the ``A``'s (a backward
recursion, no inverses, no sampling), so the covariance of the measured positions is

    R = sigma^2 I + J_n Sigma_n J_n^T.

**Measurement-vector ordering** (seed 000 Eq. 3): ``[x(t_1..t_m), y(t_1..t_m),
z(t_1..t_m)]``, i.e. row ``axis * m + i``; :func:`measurement_vector` stacks ``(m, 3)``
positions that way.  Noise columns are step-major: column ``3 k + j`` is axis j (R, S, W)
of step k, in um/s^2.

Example:
    >>> from oed.scenario import load_scenario
    >>> from inference.dynamics.linearization import Linearization
    >>> s = load_scenario("seed000-example")
    >>> lin = Linearization(s, [0.0, 600.0, 1200.0], effects=("srp",), degree=4, compiled=False)
    >>> pos, J_psi, J_theta = lin.evaluate(lin.nominal_psi(), [0.0])
    >>> pos.shape, J_psi.shape, J_theta.shape
    ((3, 3), (9, 8), (9, 1))
"""

from __future__ import annotations

import math
from functools import lru_cache

import casadi as ca
import numpy as np

from inference.dynamics.codegen import compile_functions
from inference.dynamics.effects import (
    DYNAMICS_EFFECTS,
    EffectContext,
    check_effect_names,
    get_effect,
)
from inference.dynamics.gravity import MAX_DEGREE, _check_degree
from inference.dynamics.propagator import (
    DEFAULT_STEP_S,
    integration_grid,
)
from inference.dynamics.step import (
    FRAME_SIZE,
    _frame,
    _small_accels,
    _tableau,
    accel_drag,
    accel_gravity_eci,
    omega_earth_eci,
    rk_combine,
)
from inference.noise.kernels import scenario_kernels
from oed.constants import GM_EARTH_M3_S2, UM_S2
from oed.frames import EarthRotation, brahe_epoch, initial_state_eci, rsw_basis_sx
from oed.measurements import measurement_vector
from oed.parameters import model_parameters

__all__ = [
    "measurement_vector",
    "measurement_matrix",
    "sensitivity_step_function",
    "Linearization",
]

COMPILE_FLAGS = ("-O1", "-march=native", "-fPIC", "-shared", "-fno-math-errno")
"""-O1: the ~190k-instruction step compiles in ~15 s (-O3 takes minutes) and runs at
~0.2 ms per step (degree 30, 2022 laptop-class core)."""

_AUX = 2  # [T0 (TT Julian centuries since J2000 at the epoch), arc duration (s)]


def measurement_matrix(vector, m: int) -> np.ndarray:
    """Inverse of :func:`measurement_vector`: ``(3m,)`` -> ``(m, 3)``."""
    v = np.asarray(vector, dtype=float)
    if v.shape[-1] != 3 * m:
        raise ValueError(f"vector: expected last dimension 3m = {3 * m}, got {v.shape}")
    return np.swapaxes(v.reshape(*v.shape[:-1], 3, m), -1, -2)


# --------------------------------------------------------------------------------------
# the augmented step
# --------------------------------------------------------------------------------------


def _dynamics_layout():
    """(name, offset, size) of every dynamics effect in theta_dynamics."""
    out, off = [], 0
    for n in DYNAMICS_EFFECTS:
        q = get_effect(n).n_parameters
        out.append((n, off, q))
        off += q
    return out, off


NO_SWITCH_S = 1.0e7  # "since_start" of a segment with no observable start, s


@lru_cache(maxsize=None)
def sensitivity_step_function(degree: int = 30, n_segments: int = 1, harmonics_degree: int | None = None,
                              method: str = "dop853") -> ca.Function:
    """One Runge-Kutta step of Eq. 9 + every dynamics effect, with its sensitivities.

    Signature ``(x, s, h_s, t_s, on, frac0, frac_rate, fire0, fire_rate, since_start,
    since_end, noise_rsw_um_s2, p, frame, aux) -> (x_next, s_next, A, G)``:

    * ``x`` (6) state, ``s`` (6 P) the column-major sensitivity matrix ``dx/d[x0, p]``
      (P = 6 + len(p)); ``s_next = A s + [0, B]``.
    * ``on``, ``since_start``, ``since_end`` (n_segments): thrust on/off of the step and
      the time since each segment's planned start / end at the step start (s);
      ``frac0, frac_rate`` the active segment's elapsed fraction at the step start and its
      rate (1/s); ``fire0, fire_rate`` the cumulative firing time and its rate.
    * ``p = [drag (um/s^2), a_1..a_n (um/s^2), theta_dynamics]`` with theta in registry
      order (:data:`inference.dynamics.effects.DYNAMICS_EFFECTS`).
    * ``aux = [T0, duration_s]``: TT Julian centuries since J2000 at the epoch, arc length.
    * ``A`` (36) = dx_next/dx column-major, ``G`` (18) = dx_next/dnoise column-major.

    Gravity follows :func:`inference.dynamics.step.rk_step_function`'s ``gauss2`` scheme (the
    point mass + J2 at every stage, the rest at the two Gauss points); the
    ``gravity_harmonics`` candidate (degrees N+1..M, M = ``harmonics_degree``, default
    min(70, N + 10)) is evaluated at the same two points.
    """
    degree = _check_degree(degree)
    M = min(MAX_DEGREE, degree + 10) if harmonics_degree is None else _check_degree(harmonics_degree, "harmonics_degree")
    if M <= degree:
        raise ValueError(f"harmonics_degree: expected > degree = {degree}, got {M}")
    if not (isinstance(n_segments, int) and n_segments >= 1):
        raise ValueError(f"n_segments: expected a positive integer, got {n_segments!r}")
    layout, q_dyn = _dynamics_layout()
    ns = n_segments
    n_p = 1 + ns + q_dyn
    P = 6 + n_p
    Ab, bb, cb = _tableau(method)

    x = ca.SX.sym("x", 6)
    s = ca.SX.sym("s", 6 * P)
    h = ca.SX.sym("h_s")
    t = ca.SX.sym("t_s")
    on = ca.SX.sym("on", ns)
    frac0, frac_rate = ca.SX.sym("frac0"), ca.SX.sym("frac_rate")
    fire0, fire_rate = ca.SX.sym("fire0"), ca.SX.sym("fire_rate")
    pstart, pend = ca.SX.sym("since_start", ns), ca.SX.sym("since_end", ns)
    noise = ca.SX.sym("noise_rsw_um_s2", 3)
    p = ca.SX.sym("p", n_p)
    frame = ca.SX.sym("frame", FRAME_SIZE)
    aux = ca.SX.sym("aux", _AUX)

    A, B, q = _frame(frame)
    omega = omega_earth_eci(B)
    drag_m = p[0] * UM_S2
    acc = p[1:1 + ns]
    thr_m = ca.dot(acc, on) * UM_S2
    thetas = {n: p[1 + ns + off:1 + ns + off + k] for n, off, k in layout}
    noise_m = noise * UM_S2
    r0, v0 = x[0:3], x[3:6]

    # gravity: central + J2 at every stage, the rest (and the candidate harmonics) at the
    # two Gauss points, linear in time between them (inference.dynamics.step, "gauss2").  The
    # Gauss-point values enter the Jacobians as constants (symbols substituted after
    # differentiation): their gradient is ~1e-6 of the central term's, so A_k changes by
    # O(1e-6) per step, while differentiating the ~18k-operation recursion would make the
    # step ~6x more expensive.  The residuals use the full field.
    a_cj2 = accel_gravity_eci(r0, t, A, B, q, degree, "central_j2")
    nodes = [0.5 - math.sqrt(3.0) / 6.0, 0.5 + math.sqrt(3.0) / 6.0]
    rn2 = ca.dot(r0, r0)
    jerk = -GM_EARTH_M3_S2 / (rn2 * ca.sqrt(rn2)) * (v0 - 3.0 * ca.dot(r0, v0) / rn2 * r0)
    rest_expr, harm_expr = [], []
    for g in nodes:
        sg = g * h
        r_pred = r0 + sg * v0 + (0.5 * sg * sg) * a_cj2 + (sg * sg * sg / 6.0) * jerk
        base_rest = accel_gravity_eci(r_pred, t + sg, A, B, q, degree, "rest") if degree > 2 else ca.SX.zeros(3)
        rest_expr.append(base_rest)
        harm_expr.append(accel_gravity_eci(r_pred, t + sg, A, B, q, M, "rest") - base_rest)
    rest_sym = ca.SX.sym("g_rest", 3, 2)
    harm_sym = ca.SX.sym("g_harm", 3, 2)
    rest = [rest_sym[:, 0], rest_sym[:, 1]]
    harm = [harm_sym[:, 0], harm_sym[:, 1]]

    def lin(vals, c):
        return vals[0] + (vals[1] - vals[0]) * ((c - nodes[0]) / (nodes[1] - nodes[0]))

    def f(xx, c):
        r, v = xx[0:3], xx[3:6]
        tt = t + c * h
        R, S, W = rsw_basis_sx(r, v)
        ctx = EffectContext(
            r=r, v=v, t_s=tt, R=R, S=S, W=W, thrust_m_s2=thr_m,
            segment_fraction=frac0 + c * h * frac_rate, firing_time_s=fire0 + c * h * fire_rate,
            segment_accel_m_s2=acc * UM_S2, since_start_s=pstart + c * h, since_end_s=pend + c * h,
            drag_m_s2=accel_drag(r, v, omega, drag_m), omega_eci=omega,
            T_tt_centuries=aux[0] + tt / (86400.0 * 36525.0), duration_s=aux[1],
            extra={"harmonics_m_s2": lin(harm, c)},
        )
        a = accel_gravity_eci(r, tt, A, B, q, degree, "central_j2") + lin(rest, c)
        a = a + _small_accels(r, v, omega, drag_m, thr_m, noise_m)
        for n, _, _ in layout:
            a = a + get_effect(n).accel(ctx, thetas[n])
        return ca.vertcat(v, a)

    x_next = rk_combine(f, x, h, Ab, bb, cb)
    Jx = ca.jacobian(x_next, x)
    Jp = ca.jacobian(x_next, p)
    Jn = ca.jacobian(x_next, noise)
    Smat = ca.reshape(s, 6, P)
    s_next = ca.mtimes(Jx, Smat) + ca.horzcat(ca.SX.zeros(6, 6), Jp)
    outs = ca.substitute([x_next, s_next, Jx, Jn], [ca.vec(rest_sym), ca.vec(harm_sym)],
                         [ca.vertcat(*rest_expr), ca.vertcat(*harm_expr)])
    x_next, s_next, Jx, Jn = outs
    return ca.Function(
        f"sens_{method}_{degree}_{M}_{ns}",
        [x, s, h, t, on, frac0, frac_rate, fire0, fire_rate, pstart, pend, noise, p, frame, aux],
        [x_next, ca.vec(s_next), ca.vec(Jx), ca.vec(Jn)],
        ["x", "s", "h_s", "t_s", "on", "frac0", "frac_rate", "fire0", "fire_rate", "since_start", "since_end",
         "noise_rsw_um_s2", "p", "frame", "aux"],
        ["x_next", "s_next", "A", "G"],
        {"cse": True},
    )


# --------------------------------------------------------------------------------------
# the public object
# --------------------------------------------------------------------------------------


class Linearization:
    """Positions at the measurement times and their Jacobians (seed 000 Eqs. 5, 9).

    Args:
        scenario: :class:`oed.scenario.Scenario` (epoch, thrust segments, GP kernels).
        times_s: measurement times (s since the epoch).
        effects: candidate effects whose parameters form ``theta`` (registry names, in
            this order; default none).  Every dynamics effect is in the compiled step
            regardless (zero = off), so any subset costs the same.
        degree: model gravity degree (default ``scenario.inference.gravity_degree``).
        step_s: maximum integration step (default :data:`inference.dynamics.propagator.DEFAULT_STEP_S`).
        harmonics_degree: top degree M of the ``gravity_harmonics`` candidate.
        compiled: compile the step to C (cached on disk) or use CasADi's VM.
        method: Runge-Kutta tableau (``"dop853"``, ``"dp5"``, ``"rk4"``).

    Attributes:
        psi_names: ``[x0, y0, z0, vx0, vy0, vz0, drag, a1..an]`` (m, m/s, um/s^2).
        theta_names: ``"<effect>.<parameter>"`` for the selected effects.
        grid: the :class:`inference.dynamics.propagator.IntegrationGrid`.
    """

    def __init__(self, scenario, times_s, effects=(), degree=None, step_s=None, harmonics_degree=None,
                 compiled: bool = True, method: str = "dop853", verbose: bool = False):
        if not hasattr(scenario, "maneuver") or not hasattr(scenario, "orbit"):
            raise ValueError(f"scenario: expected an oed.scenario.Scenario, got {scenario!r}")
        self.scenario = scenario
        t = np.asarray(times_s, dtype=float).reshape(-1)
        if t.size == 0 or not np.all(np.isfinite(t)) or np.any(t < 0):
            raise ValueError("times_s: expected finite measurement times >= 0 s")
        if t.size > 1 and np.any(np.diff(t) <= 0):
            raise ValueError("times_s: times must be strictly increasing")
        self.times_s = t
        self.m = t.size
        self.effects = check_effect_names(effects)
        self.degree = _check_degree(scenario.inference.gravity_degree if degree is None else degree)
        self.step_max_s = DEFAULT_STEP_S if step_s is None else float(step_s)
        self.grid = integration_grid(t, scenario.maneuver.segments_s, self.step_max_s)
        self.n_segments = scenario.maneuver.n_segments
        self.layout, self.q_dyn = _dynamics_layout()
        self._dyn_offset = {n: off for n, off, _ in self.layout}
        step = sensitivity_step_function(self.degree, self.n_segments, harmonics_degree, method)
        self.compiled = bool(compiled)
        self.compiled_now = False
        if compiled:
            (step,), self.library_path, self.compiled_now = compile_functions(
                f"thrust_oed_{step.name()}", [step], flags=COMPILE_FLAGS, verbose=verbose)
        self._step = step
        self._build_inputs()
        K = self.grid.n_steps
        self._acc = step.mapaccum("sens_steps", K, 2) if K > 0 else None
        self._cache: dict = {}

    # ------------------------------------------------------------------ set-up
    def _build_inputs(self):
        g = self.grid
        K = g.n_steps
        seg = self.scenario.maneuver.segments_s
        t0 = g.nodes_s[:-1]
        h = g.step_s
        on = g.thrust_on  # (K, ns)
        ns = self.n_segments
        frac0 = np.zeros(K)
        rate = np.zeros(K)
        for j, (a, b) in enumerate(seg):
            sel = on[:, j] > 0
            frac0[sel] = (t0[sel] - a) / (b - a)
            rate[sel] = 1.0 / (b - a)
        any_on = (on.sum(axis=1) > 0).astype(float)
        fire0 = np.concatenate([[0.0], np.cumsum(any_on * h)[:-1]]) if K else np.zeros(0)
        # a firing that starts at the epoch has no observable start time (a late start
        # there is absorbed by the initial state): its start is put far in the past, so
        # the start shift has no effect on it (and a zero sensitivity column)
        pstart = np.stack([t0 - (a if a > 1e-6 else -NO_SWITCH_S) for a, _ in seg], axis=1) if K else np.zeros((0, ns))
        pend = np.stack([t0 - b for _, b in seg], axis=1) if K else np.zeros((0, ns))
        rot = EarthRotation.from_epoch(self.scenario.orbit.epoch)
        import brahe

        e = brahe_epoch(self.scenario.orbit.epoch)
        T0 = (e.jd_as_time_system(brahe.TT) - 2451545.0) / 36525.0
        self.T0_tt_centuries = float(T0)
        self._frame = ca.DM(rot.frame_vector)
        self._aux = ca.DM([T0, max(self.scenario.maneuver.duration_s, float(self.times_s[-1]), 1.0)])
        self._grid_in = [ca.DM(h[None, :]), ca.DM(t0[None, :]), ca.DM(on.T), ca.DM(frac0[None, :]),
                         ca.DM(rate[None, :]), ca.DM(fire0[None, :]), ca.DM(any_on[None, :]),
                         ca.DM(pstart.T), ca.DM(pend.T)]

    # ------------------------------------------------------------------ names
    @property
    def psi_names(self) -> list[str]:
        return model_parameters(self.n_segments).names

    @property
    def n_psi(self) -> int:
        return 7 + self.n_segments

    @property
    def theta_names(self) -> list[str]:
        return [q for n in self.effects for q in get_effect(n).qualified_parameters()]

    @property
    def n_theta(self) -> int:
        return sum(get_effect(n).n_parameters for n in self.effects)

    def theta_slices(self) -> dict[str, slice]:
        """Slice of each selected effect in ``theta``."""
        out, off = {}, 0
        for n in self.effects:
            k = get_effect(n).n_parameters
            out[n] = slice(off, off + k)
            off += k
        return out

    def nominal_psi(self) -> np.ndarray:
        """Scenario initial state, zero drag, the scenario's true thrust (zero if none)."""
        a = self.scenario.maneuver.true_acceleration_um_s2 or (0.0,) * self.n_segments
        return np.concatenate([initial_state_eci(self.scenario.orbit), [0.0], a])

    # ------------------------------------------------------------------ evaluation
    def _check(self, psi, theta):
        psi = np.asarray(psi, dtype=float).reshape(-1)
        if psi.size != self.n_psi or not np.all(np.isfinite(psi)):
            raise ValueError(f"psi: expected {self.n_psi} finite values ({', '.join(self.psi_names)}), got {psi.shape}")
        theta = np.zeros(self.n_theta) if theta is None else np.asarray(theta, dtype=float).reshape(-1)
        if theta.size != self.n_theta or not np.all(np.isfinite(theta)):
            raise ValueError(f"theta: expected {self.n_theta} finite values ({', '.join(self.theta_names)}), "
                             f"got {theta.shape}")
        return psi, theta

    def _p_vector(self, psi, theta):
        p = np.zeros(1 + self.n_segments + self.q_dyn)
        p[0] = psi[6]
        p[1:1 + self.n_segments] = psi[7:]
        for n, sl in self.theta_slices().items():
            if get_effect(n).kind == "dynamics":
                off = 1 + self.n_segments + self._dyn_offset[n]
                p[off:off + sl.stop - sl.start] = theta[sl]
        return p

    def _run(self, psi, theta, noise=None):
        key = (psi.tobytes(), theta.tobytes(), None if noise is None else noise.tobytes())
        if key in self._cache:
            return self._cache[key]
        K = self.grid.n_steps
        P = 7 + self.n_segments + self.q_dyn
        s0 = np.zeros((6, P))
        s0[:, :6] = np.eye(6)
        p = self._p_vector(psi, theta)
        if K == 0:
            X = psi[None, :6]
            S = s0[None]
            A = np.zeros((0, 6, 6))
            G = np.zeros((0, 6, 3))
        else:
            nz = ca.DM.zeros(3, K) if noise is None else ca.DM(np.asarray(noise, float).reshape(K, 3).T)
            g = self._grid_in
            res = self._acc(ca.DM(psi[:6]), ca.DM(s0.reshape(-1, order="F")), g[0], g[1], g[2], g[3], g[4], g[5],
                            g[6], g[7], g[8], nz, ca.DM(p), self._frame, self._aux)
            Xk = np.asarray(res[0]).T  # (K, 6) states at nodes 1..K
            Sk = np.asarray(res[1]).T.reshape(K, P, 6).transpose(0, 2, 1)  # (K, 6, P)
            X = np.vstack([psi[None, :6], Xk])
            S = np.concatenate([s0[None], Sk], axis=0)
            A = np.asarray(res[2]).T.reshape(K, 6, 6).transpose(0, 2, 1)
            G = np.asarray(res[3]).T.reshape(K, 3, 6).transpose(0, 2, 1)
        out = (X, S, A, G)
        if len(self._cache) > 8:
            self._cache.clear()
        self._cache[key] = out
        return out

    def _measurement_terms(self, pos, theta):
        """Offsets of the measurement effects and their Jacobian ``(m, 3, q)``."""
        off = np.zeros_like(pos)
        J = np.zeros((self.m, 3, self.n_theta))
        for n, sl in self.theta_slices().items():
            eff = get_effect(n)
            if eff.kind != "measurement":
                continue
            if n == "measurement_bias":
                off += theta[sl][None, :]
                J[:, :, sl] = np.eye(3)[None]
            else:  # pragma: no cover - generic path for future measurement effects
                ps = ca.SX.sym("p", 3)
                th = ca.SX.sym("th", sl.stop - sl.start)
                expr = eff.measure(ps, th)
                fun = ca.Function("meas", [ps, th], [expr, ca.jacobian(expr, th)])
                for i in range(self.m):
                    o, j = fun(pos[i], theta[sl])
                    off[i] += np.asarray(o).ravel()
                    J[i, :, sl] = np.asarray(j)
        return off, J

    def trajectory(self, psi, theta=None, noise=None) -> np.ndarray:
        """States at every grid node, ``(K+1, 6)`` (m, m/s); ``noise`` (K, 3) RSW um/s^2."""
        psi, theta = self._check(psi, theta)
        return self._run(psi, theta, None if noise is None else np.asarray(noise, float))[0]

    def evaluate(self, psi, theta=None, noise=None):
        """Predicted positions and Jacobians.

        Args:
            psi: ``(7 + n,)`` base parameters (:attr:`psi_names`).
            theta: ``(q,)`` effect parameters (:attr:`theta_names`), default zeros.
            noise: optional ``(K, 3)`` RSW process noise in um/s^2 (default none).

        Returns:
            ``(positions (m, 3) m, J_psi (3m, 7+n), J_theta (3m, q))`` with rows in seed
            000 Eq. 3 order (:func:`measurement_vector`).
        """
        psi, theta = self._check(psi, theta)
        X, S, _, _ = self._run(psi, theta, None if noise is None else np.asarray(noise, float))
        idx = self.grid.measurement_index
        pos = X[idx, :3].copy()
        Sm = S[idx, :3, :]  # (m, 3, P)
        n_psi = self.n_psi
        J_psi = Sm[:, :, :n_psi]
        J_th = np.zeros((self.m, 3, self.n_theta))
        for n, sl in self.theta_slices().items():
            if get_effect(n).kind == "dynamics":
                off = n_psi + self._dyn_offset[n]
                J_th[:, :, sl] = Sm[:, :, off:off + sl.stop - sl.start]
        moff, mJ = self._measurement_terms(pos, theta)
        pos = pos + moff
        J_th = J_th + mJ
        to_rows = lambda J: np.transpose(J, (1, 0, 2)).reshape(3 * self.m, J.shape[2])  # noqa: E731
        return pos, to_rows(J_psi), to_rows(J_th)

    def noise_jacobian(self, psi, theta=None) -> np.ndarray:
        """``J_n = d(positions)/d(noise)``, ``(3m, 3K)`` in m per um/s^2: row order Eq. 3,
        column ``3k + j`` = axis j (R, S, W) of step k; ``dx_i/dn_k = Phi(t_i, t_{k+1}) G_k``
        by a backward recursion over the steps (no inverses)."""
        psi, theta = self._check(psi, theta)
        _, _, A, G = self._run(psi, theta)
        K = self.grid.n_steps
        idx = self.grid.measurement_index
        Jn = np.zeros((self.m, 3, K, 3))
        Mrow = np.zeros((self.m, 3, 6))
        C = np.eye(6)[:3]
        by_node: dict[int, list[int]] = {}
        for i, n in enumerate(idx):
            by_node.setdefault(int(n), []).append(i)
        for k in range(K - 1, -1, -1):  # loop over steps (not samples): M_i <- M_i A_k
            for i in by_node.get(k + 1, ()):
                Mrow[i] = C
            Jn[:, :, k, :] = Mrow @ G[k]
            Mrow = Mrow @ A[k]
        return np.transpose(Jn, (1, 0, 2, 3)).reshape(3 * self.m, 3 * K)

    def _axis_step_covariances(self) -> list[np.ndarray]:
        """Per-axis (K, K) covariances of the step-averaged GP noise, computed once per
        instance (they depend on the grid and the kernels only, not on psi)."""
        if getattr(self, "_axis_cov", None) is None:
            t0, h = self.grid.nodes_s[:-1], self.grid.step_s
            self._axis_cov = [k.step_average_covariance(t0, h) for k in scenario_kernels(self.scenario)]
        return self._axis_cov

    def noise_step_covariance(self) -> np.ndarray:
        """``Sigma_n`` (3K, 3K), (um/s^2)^2, of the step-averaged GP noise (step-major)."""
        s = self.scenario.inference
        K = self.grid.n_steps
        Sig = np.zeros((K, 3, K, 3))
        if s.process_noise:
            for j, Sj in enumerate(self._axis_step_covariances()):
                Sig[:, j, :, j] = Sj
        return Sig.reshape(3 * K, 3 * K)

    def noise_covariance(self, psi, theta=None, sigma_m: float | None = None, *, include_measurement: bool = True):
        """Covariance of the measured positions, ``R = sigma^2 I + J_n Sigma_n J_n^T`` (3m, 3m), m^2.

        Args:
            psi, theta: where the Jacobians are taken.
            sigma_m: measurement noise per axis (default ``scenario.measurements.sigma_m``).
            include_measurement: add ``sigma^2 I`` (False: the modelling-error part only).
        """
        sigma = self.scenario.measurements.sigma_m if sigma_m is None else float(sigma_m)
        if not (sigma >= 0):
            raise ValueError(f"sigma_m: expected >= 0, got {sigma_m!r}")
        R = np.zeros((3 * self.m, 3 * self.m))
        s = self.scenario.inference
        if s.process_noise and self.grid.n_steps:
            Jn = self.noise_jacobian(psi, theta)
            for j, Sj in enumerate(self._axis_step_covariances()):
                Jj = Jn[:, j::3]
                R += Jj @ Sj @ Jj.T
            R = 0.5 * (R + R.T)
        if include_measurement:
            R[np.diag_indices_from(R)] += sigma**2
        return R
