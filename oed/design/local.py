"""IPOPT problems for measurement timing (seed 001, Eq. 7) and thrust-segment timing.

Local problems (built once per :class:`~oed.design.problem.DesignProblem` and reused across
starts, with the fixed quantities passed as NLP parameters):

* ``"measurements"``: ``min_tau  J(Sigma_post(tau))`` subject to ``tau_{i+1} - tau_i >=
  dt_min``, ``0 <= tau_1``, ``tau_m <= T`` and blackout windows (Eq. 7 of seed 001; the
  side of each blackout a measurement lies on is fixed by the start);
* ``"segments"``: segment starts/ends as variables, ordered and non-overlapping, each at
  least ``min_segment`` long, total firing within the budget, and a final coast of at
  least ``min_coast`` so drag and thrust stay separable (seed 001, Section III);
* ``"both"``: the two jointly.

Variables are scaled by T (IPOPT sees times in [0, 1]) and the information matrix by its
uniform-schedule diagonal (see :class:`~oed.design.problem.DesignProblem`), and the objective by
its value at a reference design.

:func:`optimize_design` is the global pipeline: the convex relaxation of
:mod:`oed.design.relaxation` gives a lower bound and starting designs, which IPOPT polishes in
continuous time together with the uniform start and random multistarts; the best design,
the bound and the gap are returned.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from oed.design.information import criterion_value
from oed.design.problem import DesignProblem
from oed.design.relaxation import RelaxationResult, project_times, relax, round_weights

__all__ = ["LocalResult", "DesignResult", "solve_local", "optimize_design"]

_MODES = ("measurements", "segments", "both")


@dataclass
class LocalResult:
    tau_s: np.ndarray
    segments_s: np.ndarray
    value: float
    status: str
    success: bool
    iterations: int
    wall_time_s: float
    start: str = ""
    angles_rad: np.ndarray | None = None   # (n, 2) thrust pitch and yaw (exact designs)


@dataclass
class DesignResult:
    tau_s: np.ndarray
    segments_s: np.ndarray
    value: float
    value_uniform: float
    lower_bound: float | None
    lower_bound_kind: str
    gap: float | None
    status: str
    success: bool
    starts: list[LocalResult] = field(default_factory=list)
    relaxation: RelaxationResult | None = None
    wall_time_s: float = 0.0


def _ipopt_options(max_iter: int = 1000) -> dict:
    return {
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "print_time": False,
        "ipopt.tol": 1e-8,
        "ipopt.acceptable_tol": 1e-6,
        "ipopt.max_iter": max_iter,
        "ipopt.mu_strategy": "adaptive",
    }


def _build_solver(problem: DesignProblem, mode: str):
    """Build (once) the CasADi/IPOPT solver of one mode; cached on the problem."""
    cache = problem.__dict__.setdefault("_solvers", {})
    if mode in cache:
        return cache[mode]
    m, n, T = problem.m, problem.segments_s.shape[0], problem.T_s
    x = ca.SX.sym("x", m)          # tau / T
    sa = ca.SX.sym("sa", n)        # segment start / T
    sb = ca.SX.sym("sb", n)        # segment end / T
    ref = ca.SX.sym("ref")
    p_tau = ca.SX.sym("p_tau", m)
    p_seg = ca.SX.sym("p_seg", 2 * n)
    if mode == "measurements":
        z, tau, a, b = x, T * x, T * p_seg[:n], T * p_seg[n:]
        p = ca.vertcat(p_seg, ref)
    elif mode == "segments":
        z, tau, a, b = ca.vertcat(sa, sb), T * p_tau, T * sa, T * sb
        p = ca.vertcat(p_tau, ref)
    else:
        z, tau, a, b = ca.vertcat(x, sa, sb), T * x, T * sa, T * sb
        p = ref
    # Lifted formulation: the p(p+1)/2 entries of the scaled information matrix are
    # variables u tied to the design by equalities.  The objective then depends on u only
    # and each measurement time enters the constraints separably, so the Lagrangian
    # Hessian is block-diagonal in the times (about 10x cheaper per iteration than the
    # dense condensed problem).
    F_expr = problem.scaled_information_sym(tau, a, b)
    p_dim = F_expr.shape[0]
    iu = list(zip(*np.triu_indices(p_dim)))
    u = ca.SX.sym("u", len(iu))
    Fu = ca.SX.zeros(p_dim, p_dim)
    for k, (i, j) in enumerate(iu):
        Fu[i, j] = u[k]
        Fu[j, i] = u[k]
    J = criterion_value(Fu, problem.scale, problem.idx, problem.criterion)
    f = J - ref if problem.criterion == "D" else J / ref
    g = [u - ca.vertcat(*[F_expr[i, j] for i, j in iu])]
    z = ca.vertcat(z, u)
    info = ca.Function("info_vech", [z[: z.shape[0] - len(iu)], p], [ca.vertcat(*[F_expr[i, j] for i, j in iu])])
    if mode in ("measurements", "both"):
        g.append(x[1:] - x[:-1])                       # spacing >= dt_min / T
    if mode in ("segments", "both"):
        g.append(sb - sa)                              # length >= min_segment / T
        if n > 1:
            g.append(sa[1:] - sb[:-1])                 # ordered, non-overlapping
        g.append(ca.sum1(sb - sa))                     # firing budget
    g = ca.vertcat(*g)
    nlp = {"x": z, "f": f, "g": g, "p": p}
    solver = ca.nlpsol(f"oed_{mode}", "ipopt", nlp, _ipopt_options())
    cache[mode] = (solver, info, len(iu))
    return cache[mode]


def _g_bounds(problem: DesignProblem, mode: str):
    m, n, T = problem.m, problem.segments_s.shape[0], problem.T_s
    p = len(problem.names)
    nu = p * (p + 1) // 2
    lb, ub = [0.0] * nu, [0.0] * nu          # lifted information equalities
    if mode in ("measurements", "both"):
        lb += [problem.min_spacing_s / T] * (m - 1)
        ub += [np.inf] * (m - 1)
    if mode in ("segments", "both"):
        lb += [problem.min_segment_s / T] * n
        ub += [np.inf] * n
        if n > 1:
            lb += [0.0] * (n - 1)
            ub += [np.inf] * (n - 1)
        lb += [0.0]
        ub += [problem.firing_budget_s / T]
    return np.array(lb), np.array(ub)


def solve_local(problem: DesignProblem, mode: str = "measurements", tau0=None, segments0=None,
                start: str = "") -> LocalResult:
    """One local IPOPT solve from ``tau0`` (s) and ``segments0`` (s, (n, 2))."""
    if mode not in _MODES:
        raise ValueError(f"optimize: expected one of {', '.join(_MODES)}, got {mode!r}")
    T = problem.T_s
    tau0 = np.asarray(tau0 if tau0 is not None else problem.tau_nominal_s, dtype=float)
    seg0 = np.asarray(segments0 if segments0 is not None else problem.segments_s, dtype=float)
    solver, info, nu = _build_solver(problem, mode)
    ref0 = problem.value(tau0, seg0)
    ref = ref0 if problem.criterion == "D" else max(ref0, 1e-300)
    lbg, ubg = _g_bounds(problem, mode)
    tl, tu = problem.time_bounds(tau0)
    sl, su = problem.segment_bounds()
    segflat = np.concatenate([seg0[:, 0], seg0[:, 1]]) / T
    if mode == "measurements":
        x0, lbx, ubx, p = tau0 / T, tl, tu, np.concatenate([segflat, [ref]])
    elif mode == "segments":
        x0, lbx, ubx, p = segflat, sl, su, np.concatenate([tau0 / T, [ref]])
    else:
        x0 = np.concatenate([tau0 / T, segflat])
        lbx, ubx, p = np.concatenate([tl, sl]), np.concatenate([tu, su]), np.array([ref])
    t0 = time.perf_counter()
    u0 = np.asarray(info(x0, p)).ravel()
    x0 = np.concatenate([x0, u0])
    lbx = np.concatenate([lbx, np.full(nu, -np.inf)])
    ubx = np.concatenate([ubx, np.full(nu, np.inf)])
    sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, p=p)
    wall = time.perf_counter() - t0
    stats = solver.stats()
    z = np.asarray(sol["x"]).ravel()[:-nu]
    n = seg0.shape[0]
    if mode == "measurements":
        tau, seg = z * T, seg0
    elif mode == "segments":
        tau, seg = tau0, np.stack([z[:n], z[n:]], axis=1) * T
    else:
        tau, seg = z[: problem.m] * T, np.stack([z[problem.m: problem.m + n], z[problem.m + n:]], axis=1) * T
    # IPOPT satisfies linear constraints to its tolerance (~1e-3 s here): restore them exactly
    if mode != "measurements":
        seg = problem.repair_segments(seg)
    if mode != "segments":
        try:
            tau = project_times(tau, problem)
        except ValueError:
            tau = np.clip(tau, 0.0, T)
    status = stats.get("return_status", "unknown")
    success = bool(stats.get("success", False)) or status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    return LocalResult(tau, seg, problem.value(tau, seg), status, success, int(stats.get("iter_count", -1)),
                       wall, start)


def optimize_design(problem: DesignProblem, mode: str = "measurements", seed: int = 0,
                    multistart: int | None = None) -> DesignResult:
    """Global pipeline.

    * ``"measurements"``: the grid relaxation gives the lower bound and rounded starts;
      IPOPT polishes them in continuous time together with the uniform start and
      ``multistart`` random starts; the best feasible design is returned with its gap.
    * ``"segments"``: the measurement times stay at the scenario's schedule; IPOPT
      optimises the segment timing from the scenario's layout and random feasible ones.
      No bound is computed (the problem is not convex).
    * ``"both"``: joint IPOPT solves from the uniform and the relaxation-rounded times,
      then the measurement pipeline for the best segments and a final joint polish; the
      bound is the relaxation's for the returned segments (conditional on them).
    """
    if mode not in _MODES:
        raise ValueError(f"optimize: expected one of {', '.join(_MODES)}, got {mode!r}")
    t_start = time.perf_counter()
    rng = np.random.default_rng(seed)
    n_random = problem.multistart if multistart is None else multistart
    T = problem.T_s
    uniform = project_times(problem.tau_nominal_s, problem)
    value_uniform = problem.value(problem.tau_nominal_s, problem.segments_s)
    starts: list[LocalResult] = []

    def feasible(r: LocalResult) -> bool:
        return not problem.time_violations(r.tau_s) and (mode == "measurements" or not problem.segment_violations(r.segments_s))

    def best_of(results):
        ok = [r for r in results if r.success and feasible(r)]
        return min(ok or results, key=lambda r: r.value)

    def measurement_pipeline(segments):
        rel = relax(problem, segments)
        local = [solve_local(problem, "measurements", uniform, segments, start="uniform")]
        for k, tau0 in enumerate(round_weights(rel, problem)):
            local.append(solve_local(problem, "measurements", tau0, segments, start=f"relaxation-{k}"))
        for k in range(n_random):
            jitter = project_times(np.sort(rng.uniform(0, T, problem.m)), problem)
            local.append(solve_local(problem, "measurements", jitter, segments, start=f"random-{k}"))
        starts.extend(local)
        return rel, best_of(local)

    rel = None
    if mode == "measurements":
        rel, best = measurement_pipeline(problem.segments_s)
    elif mode == "segments":
        tau = problem.tau_nominal_s
        local = [solve_local(problem, "segments", tau, problem.segments_s, start="scenario")]
        for k in range(n_random):
            local.append(solve_local(problem, "segments", tau, problem.random_segments(rng), start=f"random-{k}"))
        starts.extend(local)
        best = best_of(local)
    else:
        rel0 = relax(problem, problem.segments_s)
        local = [solve_local(problem, "both", uniform, problem.segments_s, start="uniform")]
        for k, tau0 in enumerate(round_weights(rel0, problem, offsets=(0.5,))):
            local.append(solve_local(problem, "both", tau0, problem.segments_s, start=f"relaxation-{k}"))
        starts.extend(local)
        joint = best_of(local)
        rel, timed = measurement_pipeline(joint.segments_s)
        polish = solve_local(problem, "both", timed.tau_s, timed.segments_s, start="joint-polish")
        starts.append(polish)
        best = best_of([joint, timed, polish])
        if not np.allclose(best.segments_s, joint.segments_s):
            rel = relax(problem, best.segments_s)

    bound = rel.bound if (rel is not None and rel.success) else None
    if bound is None:
        gap = None
    elif problem.criterion == "D":
        gap = float(np.expm1((best.value - bound) / len(problem.idx)))
    else:
        gap = float((best.value - bound) / abs(bound))
    if rel is None:
        kind = "none (segment timing alone is not convex)"
    else:
        kind = "grid relaxation (step %.0f s)" % rel.grid_step_s
        if mode == "both":
            kind += ", for the returned segments"
    ok = feasible(best)
    status = best.status if ok else "infeasible: " + "; ".join(problem.time_violations(best.tau_s)
                                                               + problem.segment_violations(best.segments_s))
    return DesignResult(best.tau_s, best.segments_s, best.value, value_uniform, bound, kind, gap, status,
                        best.success and ok, starts, rel, time.perf_counter() - t_start)
