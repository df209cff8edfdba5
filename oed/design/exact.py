"""IPOPT over measurement times, segment timings and thrust directions for an information
model given as a callback (the full-dynamics model of :mod:`inference.information`, whose
noise is correlated, so the information is not a sum over the times).

The constraints are those of the analytic designer (:mod:`oed.design.local`, seed 001 Eq. 7
and Section III): ``tau_{i+1} - tau_i >= dt_min``, ``0 <= tau <= T``, the blackout side of each
measurement fixed by the start, segments ordered and at least ``min_segment`` long within the
firing budget and before the final coast; directions within ``max_off_axis_deg`` of
along-track in pitch and yaw.  Variables are scaled (times by T, angles in rad), the objective
by its value at the start.  The model supplies the criterion and its gradient; IPOPT builds a
limited-memory Hessian.

The model protocol (:class:`InformationModel`): ``evaluate(tau_s, segments_s, angles_deg,
idx=, criterion=, gradient=)`` returning an object with ``value``, ``d_tau`` (per s),
``d_segments`` (per s) and ``d_angles`` (per rad of pitch and yaw), and ``names``.
"""

from __future__ import annotations

import time
from typing import Protocol

import casadi as ca
import numpy as np
from threadpoolctl import threadpool_limits

from oed.design.local import LocalResult
from oed.design.problem import DesignProblem
from oed.design.relaxation import project_times

__all__ = ["ExactDesign", "InformationModel", "optimize_exact", "solve_exact"]


class InformationModel(Protocol):
    names: list[str]

    def evaluate(self, tau_s, segments_s=None, angles_deg=None, *, idx, criterion, gradient=False): ...


class ExactDesign:
    """Layout of the IPOPT variables ``z = [tau / T, starts / T, ends / T, angles]`` of one mode.

    Args:
        problem: the constraints (:class:`oed.design.problem.DesignProblem`).
        model: the information model; ``idx`` indexes ``model.names``.
        mode: ``"measurements"``, ``"segments"`` or ``"both"``.
        directions: also optimise each segment's pitch and yaw.
        max_off_axis_deg: bound on |pitch| and |yaw|.
    """

    def __init__(self, problem: DesignProblem, model: InformationModel, idx: list[int], mode: str,
                 directions: bool = False, max_off_axis_deg: float = 90.0):
        self.problem, self.model, self.idx, self.mode = problem, model, list(idx), mode
        self.directions = bool(directions)
        self.max_angle = np.radians(max_off_axis_deg)
        self.n = problem.segments_s.shape[0]
        self.times = mode in ("measurements", "both")
        self.segments = mode in ("segments", "both")

    def split(self, z, tau0, seg0, ang0):
        T, m, n = self.problem.T_s, self.problem.m, self.n
        k = 0
        tau, seg, ang = tau0, seg0, ang0
        if self.times:
            tau, k = z[:m] * T, m
        if self.segments:
            seg, k = np.stack([z[k:k + n], z[k + n:k + 2 * n]], axis=1) * T, k + 2 * n
        if self.directions:
            ang = z[k:k + 2 * n].reshape(n, 2)
        return tau, seg, ang

    def join(self, tau, seg, ang):
        T = self.problem.T_s
        parts = []
        if self.times:
            parts.append(tau / T)
        if self.segments:
            parts += [seg[:, 0] / T, seg[:, 1] / T]
        if self.directions:
            parts.append(ang.reshape(-1))
        return np.concatenate(parts)

    def objective(self, tau0, seg0, ang0, criterion: str):
        """``(f(z), grad f(z))`` with a one-point cache (IPOPT asks for both at each x)."""
        cache = {}

        def fg(z):
            key = z.tobytes()
            if key not in cache:
                tau, seg, ang = self.split(z, tau0, seg0, ang0)
                ev = self.model.evaluate(tau, seg, np.degrees(ang), idx=self.idx, criterion=criterion,
                                         gradient=True)
                T = self.problem.T_s
                g = []
                if self.times:
                    g.append(ev.d_tau * T)
                if self.segments:
                    g += [ev.d_segments[:, 0] * T, ev.d_segments[:, 1] * T]
                if self.directions:
                    g.append(ev.d_angles.reshape(-1))
                cache.clear()
                cache[key] = (float(ev.value), np.concatenate(g))
            return cache[key]

        return fg

    def bounds(self, tau0):
        lb, ub = [], []
        if self.times:
            tl, tu = self.problem.time_bounds(tau0)
            lb.append(tl)
            ub.append(tu)
        if self.segments:
            sl, su = self.problem.segment_bounds()
            lb.append(sl)
            ub.append(su)
        if self.directions:
            lb.append(np.full(2 * self.n, -self.max_angle))
            ub.append(np.full(2 * self.n, self.max_angle))
        return np.concatenate(lb), np.concatenate(ub)

    def constraints(self, z):
        """Linear constraints (CasADi) and their bounds."""
        pb, T, m, n = self.problem, self.problem.T_s, self.problem.m, self.n
        g, lb, ub = [], [], []
        k = 0
        if self.times:
            x = z[:m]
            g.append(x[1:] - x[:-1])
            lb += [pb.min_spacing_s / T] * (m - 1)
            ub += [np.inf] * (m - 1)
            k = m
        if self.segments:
            sa, sb = z[k:k + n], z[k + n:k + 2 * n]
            g.append(sb - sa)
            lb += [pb.min_segment_s / T] * n
            ub += [np.inf] * n
            if n > 1:
                g.append(sa[1:] - sb[:-1])
                lb += [0.0] * (n - 1)
                ub += [np.inf] * (n - 1)
            g.append(ca.sum1(sb - sa))
            lb.append(0.0)
            ub.append(pb.firing_budget_s / T)
        return (ca.vertcat(*g) if g else ca.MX(0, 1)), np.array(lb), np.array(ub)


class _Criterion(ca.Callback):
    """``f(z)`` as a CasADi function whose Jacobian is the model's gradient."""

    def __init__(self, n: int, fg, scale: float, shift: float):
        ca.Callback.__init__(self)
        self.n_z, self.fg, self.scale, self.shift = n, fg, scale, shift
        self.construct("criterion", {"enable_fd": False})

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self.n_z, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(1, 1)

    def eval(self, arg):
        v, _ = self.fg(np.asarray(arg[0], dtype=float).ravel())
        return [(v - self.shift) / self.scale]

    def has_jacobian(self):
        return True

    def get_jacobian(self, name, inames, onames, opts):
        self._jac = _Gradient(self.n_z, self.fg, self.scale, name, opts)
        return self._jac


class _Gradient(ca.Callback):
    def __init__(self, n, fg, scale, name, opts):
        ca.Callback.__init__(self)
        self.n_z, self.fg, self.scale = n, fg, scale
        self.construct(name, dict(opts, enable_fd=False))

    def get_n_in(self):
        return 2

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self.n_z, 1) if i == 0 else ca.Sparsity.dense(1, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(1, self.n_z)

    def eval(self, arg):
        _, g = self.fg(np.asarray(arg[0], dtype=float).ravel())
        return [ca.DM(g[None, :] / self.scale)]


def solve_exact(layout: ExactDesign, criterion: str, tau0, seg0, ang0, start: str = "",
                max_iter: int = 300) -> LocalResult:
    """One local IPOPT solve from ``(tau0, seg0, ang0)`` (s, s, rad).

    Returns:
        :class:`oed.design.local.LocalResult` (``angles_rad`` set).
    """
    pb = layout.problem
    tau0 = np.asarray(tau0, dtype=float)
    seg0 = np.asarray(seg0, dtype=float).reshape(-1, 2)
    ang0 = np.asarray(ang0, dtype=float).reshape(-1, 2)
    fg = layout.objective(tau0, seg0, ang0, criterion)
    z0 = layout.join(tau0, seg0, ang0)
    v0, _ = fg(z0)
    scale, shift = (1.0, v0) if criterion == "D" else (max(abs(v0), 1e-300), 0.0)
    f = _Criterion(z0.size, fg, scale, shift)
    z = ca.MX.sym("z", z0.size)
    g, lbg, ubg = layout.constraints(z)
    opts = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False, "ipopt.tol": 1e-7,
            "ipopt.acceptable_tol": 1e-5, "ipopt.max_iter": max_iter, "ipopt.hessian_approximation": "limited-memory",
            "ipopt.mu_strategy": "adaptive", "ipopt.bound_relax_factor": 0.0}
    solver = ca.nlpsol("exact_design", "ipopt", {"x": z, "f": f(z), "g": g}, opts)
    lbx, ubx = layout.bounds(tau0)
    t0 = time.perf_counter()
    with threadpool_limits(1, user_api="blas"):  # per-iteration factorisations are small
        sol = solver(x0=np.clip(z0, lbx, ubx), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    wall = time.perf_counter() - t0
    stats = solver.stats()
    tau, seg, ang = layout.split(np.asarray(sol["x"]).ravel(), tau0, seg0, ang0)
    if layout.segments:
        seg = pb.repair_segments(seg)
    if layout.times:
        tau = project_times(tau, pb)
    value = float(layout.model.evaluate(tau, seg, np.degrees(ang), idx=layout.idx, criterion=criterion).value)
    status = stats.get("return_status", "unknown")
    ok = bool(stats.get("success", False)) or status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    return LocalResult(tau, seg, value, status, ok, int(stats.get("iter_count", -1)), wall, start, ang)


def optimize_exact(layout: ExactDesign, criterion: str, angles0_rad, *, seed: int = 0, multistart: int = 2,
                   extra_starts=(), progress: bool = False) -> tuple[LocalResult, list[LocalResult]]:
    """Multistart IPOPT: the uniform schedule with the scenario's layout, ``extra_starts``
    (``(name, tau_s, segments_s)``, e.g. the analytic designer's optimum) and ``multistart``
    random feasible starts; the best feasible local optimum and all of them.

    There is no convexity here (correlated noise, thrust timing and direction), so the
    spread of the local optima is part of the answer.
    """
    pb = layout.problem
    rng = np.random.default_rng(seed)
    uniform = project_times(pb.tau_nominal_s, pb)
    ang0 = np.asarray(angles0_rad, dtype=float).reshape(-1, 2)
    starts = [("uniform", uniform, pb.segments_s)] + [(n, project_times(t, pb), s) for n, t, s in extra_starts]
    for k in range(multistart):
        tau = project_times(np.sort(rng.uniform(0, pb.T_s, pb.m)), pb) if layout.times else uniform
        seg = pb.random_segments(rng) if layout.segments else pb.segments_s
        starts.append((f"random-{k}", tau, seg))
    from tqdm.auto import tqdm

    results = []
    for k, (name, tau, seg) in enumerate(tqdm(starts, desc="IPOPT starts", disable=not progress)):
        a0 = ang0 if (not layout.directions or k == 0) else rng.uniform(-0.5, 0.5, ang0.shape) * layout.max_angle
        try:
            results.append(solve_exact(layout, criterion, tau, seg, a0, start=name))
        except ValueError as err:  # a start whose design cannot separate the parameters
            results.append(LocalResult(tau, seg, np.inf, f"failed: {err}", False, 0, 0.0, name, a0))

    def feasible(r):
        return np.isfinite(r.value) and not pb.time_violations(r.tau_s) and (
            not layout.segments or not pb.segment_violations(r.segments_s))

    ok = [r for r in results if r.success and feasible(r)] or [r for r in results if feasible(r)] or results
    return min(ok, key=lambda r: r.value), results
