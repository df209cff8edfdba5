"""Convex relaxation of the measurement-timing problem and its certified lower bound.

On a fine grid t_1..t_N over [0, T] (blackout interiors removed) each candidate time gets
a weight w_j in [0, 1]; the information matrix is linear in the weights,

    F(w) = P0 + sum_j w_j G_j G_j^T,   G_j = [h_r(t_j), h_s(t_j)] / sigma,

with sum_j w_j = m and the spacing constraint relaxed to a sliding window: every half-open
window [t_j, t_j + dt_min) holds a total weight of at most 1 (a schedule with spacing
>= dt_min puts at most one measurement in any such window).  The A-, D- and single-variance
criteria are convex in F, hence in w, so IPOPT finds the global optimum of the relaxation.

The bound reported is certified, not just IPOPT's objective: for a convex f and the
polytope W of feasible weights, ``f(w*) + min_{v in W} grad f(w*)^T (v - w*)`` is a lower
bound on min_W f (the Frank-Wolfe duality gap); the inner minimum is a linear programme
solved with SciPy's HiGHS.  The bound holds for designs on the grid; the manual discusses
the grid step (docs/reference/methods.md).

The problem is lifted for speed: IPOPT's variables are the weights and the p(p+1)/2
entries of F, tied by linear equalities, so the Hessian is only p(p+1)/2 square.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy import sparse
from scipy.optimize import linprog

from oed.design.information import block_criterion, criterion_value, selection_matrix

__all__ = ["RelaxationResult", "relax", "round_weights", "project_times", "information_gain"]


@dataclass
class RelaxationResult:
    t_s: np.ndarray
    weights: np.ndarray
    value: float          # criterion at the relaxed optimum
    bound: float          # certified lower bound (<= value)
    success: bool
    status: str
    grid_step_s: float
    wall_time_s: float
    segments_s: np.ndarray


def _grid(problem, step_s: float) -> np.ndarray:
    T = problem.T_s
    n = int(np.ceil(T / step_s - 1e-9))
    t = np.linspace(0.0, T, n + 1)
    keep = np.ones(t.size, dtype=bool)
    for a, b in problem.blackout_s:
        keep &= ~((t > a) & (t < b))
    return t[keep]


def _window_matrix(t: np.ndarray, spacing_s: float) -> sparse.csr_matrix:
    """Row j sums the weights in [t_j, t_j + spacing); only rows with >= 2 entries."""
    if spacing_s <= 0:
        return sparse.csr_matrix((0, t.size))
    hi = np.searchsorted(t, t + spacing_s - 1e-9 * max(spacing_s, 1.0), side="left")
    rows, cols = [], []
    r = 0
    for j in range(t.size):
        if hi[j] - j >= 2:
            rows.extend([r] * (hi[j] - j))
            cols.extend(range(j, hi[j]))
            r += 1
    return sparse.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(r, t.size))


def _criterion_and_gradient(F: np.ndarray, G: np.ndarray, problem):
    """Criterion of F^-1 (scaled) and its gradient w.r.t. the weights (NumPy)."""
    E = selection_matrix(problem.scale, problem.idx)
    X = np.linalg.solve(F, E)                   # F^-1 E  (p, k)
    S = E.T @ X
    # d f / d w_j = -tr(B X^T G_j G_j^T X) with B = I (A) or S^-1 (D)
    B = np.linalg.inv(S) if problem.criterion == "D" else np.eye(len(problem.idx))
    Y = np.einsum("pk,npc->nkc", X, G)          # X^T G_j  (N, k, 2)
    grad = -np.einsum("nkc,kl,nlc->n", Y, B, Y)
    return block_criterion(S, problem.criterion), grad


def information_gain(problem, t_s, tau_s, segments_s=None) -> np.ndarray:
    """Decrease of the criterion per unit weight added at each time (``-grad f``) for the
    design ``tau_s``: at an optimum it peaks where the measurements are (an optimality
    check in the spirit of the general equivalence theorem)."""
    seg = problem.segments_s if segments_s is None else segments_s
    Gd = problem.grid_rows(np.asarray(tau_s, dtype=float), seg)
    F = np.diag(problem.scale) @ problem.prior_info @ np.diag(problem.scale) + np.einsum("npc,nqc->pq", Gd, Gd)
    G = problem.grid_rows(np.asarray(t_s, dtype=float), seg)
    return -_criterion_and_gradient(F, G, problem)[1]


def relax(problem, segments_s=None, grid_step_s: float | None = None,
          certify_step_s: float | None = 10.0) -> RelaxationResult:
    """Solve the grid relaxation with IPOPT and certify its lower bound (see module doc).

    The relaxation is solved on a grid of ``grid_step_s`` and certified on the finer grid of
    ``certify_step_s`` (which contains every coarse-grid design), so the bound holds for
    every design on the fine grid.  ``certify_step_s=None`` certifies on the solve grid.
    """
    t0 = time.perf_counter()
    if problem.measurement_covariance is not None:
        raise ValueError(
            "measurement_covariance: the relaxation needs measurements that are independent between times; "
            "use the local optimiser for a full measurement covariance"
        )
    seg = problem.segments_s if segments_s is None else np.asarray(segments_s, dtype=float)
    step = problem.grid_step_s if grid_step_s is None else grid_step_s
    t = _grid(problem, step)
    N = t.size
    if N < problem.m:
        raise ValueError(f"design.grid_step_s: {step} s gives {N} grid times, fewer than {problem.m} measurements")
    G = problem.grid_rows(t, seg)                       # (N, p, 2)
    p = G.shape[1]
    iu = np.triu_indices(p)
    A = np.einsum("npc,nqc->pqn", G, G)[iu]             # (nu, N)
    D = np.diag(problem.scale)
    F0 = D @ problem.prior_info @ D
    Wwin = _window_matrix(t, problem.min_spacing_s)

    w = ca.MX.sym("w", N)
    u = ca.MX.sym("u", len(iu[0]))
    # reference value for scaling: the uniform-weight design
    w_ref = np.full(N, problem.m / N)
    F_ref = F0 + np.einsum("n,npc,nqc->pq", w_ref, G, G)
    ref = _criterion_and_gradient(F_ref, G[:1], problem)[0]
    # build the objective with SX in u only (small), then call it on the MX variable
    us = ca.SX.sym("u", len(iu[0]))
    Fs = ca.SX.zeros(p, p)
    for k, (i, j) in enumerate(zip(*iu)):
        Fs[i, j] = us[k]
        if i != j:
            Fs[j, i] = us[k]
    Js = criterion_value(Fs, problem.scale, problem.idx, problem.criterion)
    fs = Js - ref if problem.criterion == "D" else Js / ref
    fobj = ca.Function("relax_obj", [us], [fs])
    Acsr = sparse.csr_matrix(A)
    Wc = Wwin.tocsc() if Wwin.shape[0] else None
    g_parts = [u - ca.mtimes(ca.DM(A), w), ca.sum1(w)]
    if Wc is not None:
        Wdm = ca.DM(ca.Sparsity(Wc.shape[0], Wc.shape[1], Wc.indptr.tolist(), Wc.indices.tolist()),
                    Wc.data.tolist())
        g_parts.append(ca.mtimes(Wdm, w))
    nlp = {"x": ca.vertcat(w, u), "f": fobj(u), "g": ca.vertcat(*g_parts)}
    opts = {
        "ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False,
        "ipopt.tol": 1e-9, "ipopt.max_iter": 500,
        "ipopt.jac_c_constant": "yes", "ipopt.jac_d_constant": "yes",
        "ipopt.mu_strategy": "adaptive",
    }
    solver = ca.nlpsol("oed_relax", "ipopt", nlp, opts)
    nu = len(iu[0])
    vF0 = F0[iu]
    x0 = np.concatenate([w_ref, vF0 + Acsr @ w_ref])
    nw = Wwin.shape[0]
    lbg = np.concatenate([vF0, [problem.m], np.full(nw, -np.inf)])
    ubg = np.concatenate([vF0, [problem.m], np.ones(nw)])
    lbx = np.concatenate([np.zeros(N), np.full(nu, -np.inf)])
    ubx = np.concatenate([np.ones(N), np.full(nu, np.inf)])
    sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    stats = solver.stats()
    wopt = np.clip(np.asarray(sol["x"]).ravel()[:N], 0.0, 1.0)
    F = F0 + np.einsum("n,npc,nqc->pq", wopt, G, G)
    value, _ = _criterion_and_gradient(F, G, problem)
    # certificate on the fine grid: min over its polytope of the linearisation (HiGHS)
    if certify_step_s is not None and certify_step_s < step:
        tf = np.union1d(_grid(problem, certify_step_s), t)
        Gf = problem.grid_rows(tf, seg)
        wf = np.zeros(tf.size)
        wf[np.searchsorted(tf, t)] = wopt
        Wf = _window_matrix(tf, problem.min_spacing_s)
    else:
        tf, Gf, wf, Wf = t, G, wopt, Wwin
    _, grad = _criterion_and_gradient(F, Gf, problem)
    nf = Wf.shape[0]
    lp = linprog(grad, A_ub=Wf if nf else None, b_ub=np.ones(nf) if nf else None, A_eq=np.ones((1, tf.size)),
                 b_eq=[problem.m], bounds=(0.0, 1.0), method="highs")
    # min(): IPOPT's w may violate a window by its tolerance, which could lift the bound
    bound = min(value, value + float(lp.fun - grad @ wf)) if lp.status == 0 else float("nan")
    step = tf[1] - tf[0] if tf.size > 1 else step
    status = stats.get("return_status", "unknown")
    success = bool(stats.get("success", False)) and lp.status == 0
    return RelaxationResult(t, wopt, value, bound, success, status, step, time.perf_counter() - t0, seg)


def project_times(tau_s, problem) -> np.ndarray:
    """Nearest feasible schedule: sorted, out of blackouts, spacing >= dt_min, in [0, T].

    A forward pass pushes times later to restore the spacing, a backward pass pulls them
    back inside [0, T]; blackouts are skipped to their nearer edge.  Raises ValueError when
    no feasible schedule with m times exists.
    """
    T, dt = problem.T_s, problem.min_spacing_s
    tau = np.sort(np.clip(np.asarray(tau_s, dtype=float), 0.0, T))
    bl = problem.blackout_s

    def out_forward(x):
        for a, b in bl:
            if a < x < b:
                x = b
        return x

    def out_backward(x):
        for a, b in bl[::-1]:
            if a < x < b:
                x = a
        return x

    for _ in range(3):
        for i in range(tau.size):
            x = tau[i] if i == 0 else max(tau[i], tau[i - 1] + dt)
            tau[i] = out_forward(x)
        for i in range(tau.size - 1, -1, -1):
            x = min(tau[i], T) if i == tau.size - 1 else min(tau[i], tau[i + 1] - dt)
            tau[i] = out_backward(x)
        if not problem.time_violations(tau):
            return tau
    raise ValueError(
        f"measurements: no feasible schedule of {problem.m} times with spacing >= {dt} s in [0, {T}] s "
        "outside the blackouts"
    )


def round_weights(rel: RelaxationResult, problem, offsets=(0.5, 0.3, 0.7)) -> list[np.ndarray]:
    """Schedules from the relaxed weights: time i is where the cumulative weight reaches
    i - 1 + offset, then projected onto the feasible set."""
    cw = np.cumsum(rel.weights)
    out = []
    for off in offsets:
        levels = np.arange(problem.m) + off
        idx = np.minimum(np.searchsorted(cw, levels - 1e-12), rel.t_s.size - 1)
        out.append(project_times(rel.t_s[idx], problem))
    return out
