"""The linearised fit of a campaign updated downlink by downlink, at the cost of the new data.

A campaign's chained modelling-error covariance (:mod:`inference.estimation.chained`) is a
Kalman filter over chunks of :data:`~inference.estimation.chained.CHAIN_ARC_H`: its whitening is
lower block-triangular in time, so the whitened rows of a chunk depend on that chunk's fixes and
on what the earlier chunks left, the deviation estimate ``d`` and its covariance ``P`` at the
chunk's start.  Once a chunk is complete (the data have passed its end) its rows never change
but through the linearisation, and they are folded into a square-root information summary
(Bierman, "Factorization Methods for Discrete Sequential Estimation", ch. V; Tapley, Schutz and
Born, Sect. 5.7) about a reference ``psi_ref``:

    |z_c(psi)|^2 = |z_c - Z_c delta|^2,    delta = (psi - psi_ref) / scales,
    Lam = sum_c Z_c^T Z_c,   eta = sum_c Z_c^T z_c,   rho = sum_c z_c^T z_c,

while ``d`` is carried for the residual and every scaled Jacobian column, ``d_r(psi) = d_r -
d_J delta``.  An update refits only the chunks the new fixes fall in (the last incomplete one
and any new ones), with the summary as ``q`` pseudo-rows ``b - U delta`` (``U^T U = Lam``,
``U^T b = eta``), so its cost is that of the new data and the chunk they extend, not of the
whole arc.  The chunks are the campaign's (:func:`campaign_boundaries_s`), whatever prefix has
arrived, so that a chunk's fixes never change between updates.

Each update is a damped Gauss-Newton fit from the previous estimate: with the whitening there and
the Jacobian held (a chord iteration: a trial step costs one propagation), then with the whitening
rebuilt where that ends and exact Jacobians to the optimum (again while the optimum moves more
than :data:`R_MOVE_SIGMA` from where the whitening was taken); the error bar and chi^2 are taken
with the whitening rebuilt at the estimate (as the full fit does: R and J at the same psi).  The Jacobian is the central
differences of the propagator (:class:`~inference.estimation.chained.DifferencedJacobian`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from inference.estimation.chained import (
    CHAIN_ARC_H,
    ChainedWhitener,
    DifferencedJacobian,
    no_step_noise,
)
from inference.estimation.gauss_newton import damped_gauss_newton
from inference.estimation.priors import prior_spec
from oed.measurements import measurement_vector

__all__ = ["MAX_PASSES", "R_MOVE_SIGMA", "STATE_FILE", "ChainState", "campaign_boundaries_s", "campaign_bounds", "sequential_fit", "srif_rows"]

STATE_FILE = "inflight_state.npz"
R_MOVE_SIGMA = 0.1
"""A pass ends the fit when its optimum lies within this many posterior sigmas of where its R was
taken (every free parameter); else R is taken again there, up to :data:`MAX_PASSES` passes."""
MAX_PASSES = 4


def campaign_boundaries_s(duration_s: float, chunk_h: float = CHAIN_ARC_H) -> np.ndarray:
    """Chunk boundary times of a campaign of ``duration_s``, s: ``ceil(T / chunk_h)`` near-equal
    chunks as :func:`inference.noise.empirical.chunk_bounds` cuts the whole arc (one chunk for an
    arc up to ``1.25 chunk_h``).

    Example:
        >>> campaign_boundaries_s(96 * 3600.0) / 3600.0
        array([ 0., 24., 48., 72., 96.])
    """
    T, L = float(duration_s), chunk_h * 3600.0
    if not T > 0:
        raise ValueError(f"duration_s: expected a positive campaign length, got {duration_s!r}")
    n = 1 if T <= 1.25 * L else math.ceil(T / L - 1e-9)
    return T * np.arange(n + 1) / n


def campaign_bounds(nodes_s, boundaries_s) -> tuple[list[int], int]:
    """The node indices of the campaign's chunks on a prefix's grid, and how many of its chunks
    are complete (the grid reaches their end).

    Returns:
        ``(bounds, complete)``: ``bounds`` from 0 to the last node (``len - 1`` chunks, the last
        one possibly cut short by the end of the data).
    """
    nodes = np.asarray(nodes_s, dtype=float)
    K = nodes.size - 1
    bounds, complete = [0], 0
    for tb in np.asarray(boundaries_s, dtype=float)[1:]:
        if tb > nodes[K] + 1e-6:
            break
        i = int(np.searchsorted(nodes, tb - 1e-6))
        if i < K or abs(nodes[K] - tb) <= 1e-6:
            if i > bounds[-1]:
                bounds.append(i)
            complete += 1
    if bounds[-1] != K:
        bounds.append(K)
    return bounds, complete


def srif_rows(info, eta) -> tuple[np.ndarray, np.ndarray]:
    """``(U, b)`` with ``U^T U = info`` and ``U^T b = eta`` (``q`` pseudo-rows of a folded summary;
    directions without information get zero rows)."""
    w, V = np.linalg.eigh(0.5 * (info + info.T))
    keep = w > 1e-12 * max(float(w.max(initial=0.0)), 1e-300)
    U = np.sqrt(w[keep])[:, None] * V[:, keep].T
    b = (V[:, keep].T @ eta) / np.sqrt(w[keep])
    return U, b


@dataclass
class ChainState:
    """What an update leaves to the next one (saved as :data:`STATE_FILE` in the update's folder).

    Attributes:
        parameters: the fit's parameter names; ``free`` which are estimated.
        scales: the prior sigmas of the free parameters (the scaled units of ``delta``).
        psi_ref: the reference of the folded summary; ``psi`` the last estimate.
        boundaries_s: the campaign's chunk boundaries (:func:`campaign_boundaries_s`).
        chunk: the first chunk not folded; ``folded_fixes`` the fixes before it.
        P: ``(6, 6)`` covariance of the state deviation at that chunk's start.
        d: ``(6, 1 + q)`` the filter's deviation estimate there for the residual and the scaled
            Jacobian columns, about ``psi_ref``.
        info, eta, rho: the folded rows' ``Z^T Z``, ``Z^T z`` and ``z^T z`` about ``psi_ref``.
        times_s, positions_m, covariance_m2: every fix used so far (GCRF m; the noise covariance
            the data gave, m^2, NaN for a fix without).
        updates: one record per update (time of the last fix, fixes, seconds).
        scenario: the name of the campaign's scenario.
    """

    parameters: list
    free: np.ndarray
    scales: np.ndarray
    psi_ref: np.ndarray
    psi: np.ndarray
    boundaries_s: np.ndarray
    chunk: int
    folded_fixes: int
    P: np.ndarray
    d: np.ndarray
    info: np.ndarray
    eta: np.ndarray
    rho: float
    times_s: np.ndarray
    positions_m: np.ndarray
    covariance_m2: np.ndarray
    updates: list = field(default_factory=list)
    scenario: str = ""

    @classmethod
    def empty(cls, parameters, free, scales, psi, boundaries_s) -> ChainState:
        q = int(np.count_nonzero(free))
        return cls(list(parameters), np.asarray(free, bool), np.asarray(scales, float), np.array(psi, float),
                   np.array(psi, float), np.asarray(boundaries_s, float), 0, 0, np.zeros((6, 6)),
                   np.zeros((6, 1 + q)), np.zeros((q, q)), np.zeros(q), 0.0, np.zeros(0), np.zeros((0, 3)),
                   np.zeros((0, 3, 3)))

    def save(self, path) -> Path:
        path = Path(path)
        data = {f.name: getattr(self, f.name) for f in fields(self)}
        data["parameters"] = np.array(self.parameters)
        data["updates"] = np.array(repr(self.updates))
        np.savez(path, **data)
        return path

    @classmethod
    def load(cls, path) -> ChainState:
        import ast

        with np.load(Path(path), allow_pickle=False) as z:
            kw = {f.name: z[f.name] for f in fields(cls)}
        kw["parameters"] = [str(p) for p in kw["parameters"]]
        kw["updates"] = ast.literal_eval(str(kw["updates"]))
        kw["chunk"], kw["folded_fixes"], kw["rho"] = int(kw["chunk"]), int(kw["folded_fixes"]), float(kw["rho"])
        kw["scenario"] = str(kw["scenario"])
        return cls(**kw)


def _chain(lin, scenario, psi, obs, bounds, state):
    carry = scenario.inference.process_noise
    return ChainedWhitener(lin, psi, lin.step_covariance if carry else no_step_noise, obs.covariance_m2,
                           bounds=bounds, start_chunk=state.chunk, carried_covariance=state.P)


def sequential_fit(scenario, obs, settings, state: ChainState, *, lin=None):
    """One update: the fit of every fix in ``obs`` (the earlier ones and the new downlink) with the
    chunks before ``state.chunk`` as their folded summary.

    Args:
        scenario: the campaign's scenario (modelling error resolved).
        obs: :class:`inference.estimation.observations.Observations` of all the fixes so far,
            starting with ``state.times_s``.
        settings: resolved :class:`inference.estimation.settings.EstimationSettings`.
        state: the previous update's :class:`ChainState` (or :meth:`ChainState.empty` about a start).
        lin: a ready :class:`inference.dynamics.linearization.Linearization` for ``obs.times_s``.

    Returns:
        dict: ``psi``, ``covariance`` (p x p), ``chi2`` (the data's, folded rows included),
        ``dof``, ``result`` (:class:`~inference.estimation.gauss_newton.GaussNewtonResult`),
        ``state`` (the new :class:`ChainState`), ``new_fix_chi2`` (per new fix after the update,
        :meth:`~inference.estimation.chained.ChainedWhitener.fix_chi2`, a glitch screen), ``lin``,
        ``residual_m`` and ``timings_s``.
    """
    from inference.dynamics.linearization import Linearization

    t_all = time.perf_counter()
    timings = {}
    names, free, scales = state.parameters, state.free, state.scales
    fi = np.nonzero(free)[0]
    if lin is None:
        t0 = time.perf_counter()
        lin = Linearization(scenario, obs.times_s, effects=(), degree=settings.degree, step_s=settings.step_s,
                            compiled=settings.compiled)
        timings["linearization_build_s"] = time.perf_counter() - t0
    spec = prior_spec(scenario, obs.times_s, obs.positions_m, names=names)
    mu, sd = spec.center, spec.sigma
    bounds, complete = campaign_bounds(lin.grid.nodes_s, state.boundaries_s)
    if complete < state.chunk:
        raise ValueError(f"state: {state.chunk} chunks are folded but the data reach the end of {complete}")
    dj = DifferencedJacobian(lin, scenario, obs.times_s, fi, scales, len(names))
    y = obs.vector_m
    U, b = srif_rows(state.info, state.eta)
    const = state.rho - float(b @ b)
    d_r, d_J = state.d[:, 0], state.d[:, 1:]

    last: dict = {}  # the last two exact evaluations: the propagator's differences cost 2 q + 1 members

    def evaluate(psi):
        key = psi.tobytes()
        if key not in last:
            while len(last) >= 2:
                last.pop(next(iter(last)))
            last[key] = dj.evaluate(psi)[:2]
        return last[key]

    def carried(psi):
        delta = (psi - state.psi_ref)[fi] / scales
        return delta, d_r - d_J @ delta

    def rows(psi, W, states=False):
        p, J = evaluate(psi)
        r = y - measurement_vector(p)
        delta, c_r = carried(psi)
        out = W.whiten(np.column_stack([r, J[:, fi] * scales[None, :]]), carried=np.column_stack([c_r, d_J]),
                       states=states)
        return (out, r, delta)

    def stacked(psi, zw, Jw, delta, r, Z):
        zs = b - U @ delta
        zp = (mu[fi] - psi[fi]) / sd[fi]
        z = np.concatenate([zw, zs, zp])
        Ja = np.vstack([Jw, U, np.diag(scales / sd[fi])])
        chi2 = float(zw @ zw + zs @ zs + const)
        return z, Ja, float(z @ z), {"chi2": chi2, "residual_m": r, "whitened": Z}

    def assembler(W):
        def assemble(psi):
            Z, r, delta = rows(psi, W)
            return stacked(psi, Z[:, 0], Z[:, 1:], delta, r, Z)
        return assemble

    def frozen_assembler(W, psi0):
        """The Jacobian held at ``psi0`` (a chord Gauss-Newton): each trial costs one propagation."""
        Z0 = rows(psi0, W)[0]
        Jw = Z0[:, 1:]

        def assemble(psi):
            p = dj.fm.propagate(psi[None, :])[0]
            r = y - measurement_vector(p)
            delta, c_r = carried(psi)
            zw = W.whiten(r, carried=c_r)
            return stacked(psi, zw, Jw, delta, r, None)
        return assemble

    def apply(psi, delta):
        out = psi.copy()
        out[fi] += delta * scales
        return out

    # from the previous estimate with R there and the Jacobian held (a chord phase); then R rebuilt
    # where that phase ends and exact Jacobians to the optimum, again until the optimum lies within
    # R_MOVE_SIGMA of where R was taken (the full fit's passes: R taken
    # on the previous estimate's trajectory, with the new firings' thrusts still at the prior, moved
    # a week's estimate by 0.6 sigma); the error bar and chi^2 with R rebuilt at the estimate itself
    # (an R taken away from the J it whitens reads a spurious remainder as information: the same
    # week gave sigma(drag) 13 % small with R where the exact phase began)
    t0 = time.perf_counter()
    W = _chain(lin, scenario, state.psi, obs, bounds, state)
    timings["whitening_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    res0 = damped_gauss_newton(frozen_assembler(W, state.psi), apply, state.psi, max_iter=settings.max_iter)
    timings["fit_s"] = time.perf_counter() - t0
    psi_R, passes = res0.x, 0
    while True:  # R where the last pass ended, until the optimum lies within 0.1 sigma of it
        t0 = time.perf_counter()
        W = None
        W = _chain(lin, scenario, psi_R, obs, bounds, state)
        timings["whitening_s"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        res = damped_gauss_newton(assembler(W), apply, psi_R, max_iter=settings.max_iter)
        timings["fit_s"] += time.perf_counter() - t0
        passes += 1
        moved = np.abs((res.x - psi_R)[fi] / scales) / np.sqrt(np.diag(np.linalg.inv(res.Ja.T @ res.Ja)))
        if float(moved.max()) < R_MOVE_SIGMA or passes == MAX_PASSES:
            break
        psi_R = res.x
    timings["passes"] = passes
    psi = res.x
    t0 = time.perf_counter()
    W = None
    W = _chain(lin, scenario, psi, obs, bounds, state)
    timings["whitening_s"] += time.perf_counter() - t0
    z, Ja, cost, extra = assembler(W)(psi)
    # the chord phase only brings the start: it may stall where its held Jacobian is off; the exact
    # phase's status is the fit's
    res = dataclasses.replace(res, z=z, Ja=Ja, cost=cost, extra=extra, iterations=res0.iterations + res.iterations,
                              history=res0.history + res.history)
    cov_s = np.linalg.inv(Ja.T @ Ja)
    cov = np.zeros((len(names), len(names)))
    cov[np.ix_(fi, fi)] = cov_s * scales[:, None] * scales[None, :]

    # fold the chunks the data have completed, about the same reference
    (Z, after), _, delta = rows(psi, W, states=True)
    info, eta, rho = state.info.copy(), state.eta.copy(), state.rho
    fixes_per_chunk = [f.size for f in W.chunk_fixes]
    n_fold = complete - state.chunk
    row = 0
    for c in range(n_fold):
        Zc = Z[row:row + 3 * fixes_per_chunk[c]]
        row += 3 * fixes_per_chunk[c]
        zc = Zc[:, 0] + Zc[:, 1:] @ delta  # about psi_ref: z_c - Z_c (delta' - delta)
        info += Zc[:, 1:].T @ Zc[:, 1:]
        eta += Zc[:, 1:].T @ zc
        rho += float(zc @ zc)
    if n_fold:
        dc = after[n_fold - 1]
        new_d = np.column_stack([dc[:, 0] + dc[:, 1:] @ delta, dc[:, 1:]])
        P = W.carried[n_fold - 1]
    else:
        new_d, P = state.d, state.P
    new = ChainState(list(names), free, scales, state.psi_ref, psi, state.boundaries_s, state.chunk + n_fold,
                     state.folded_fixes + int(sum(fixes_per_chunk[:n_fold])), P, new_d, info, eta, rho,
                     obs.times_s.copy(), obs.positions_m.copy(),
                     np.where(obs.own_covariance[:, None, None], obs.covariance_m2, np.nan), list(state.updates),
                     scenario.name)
    # the new fixes' whitened residuals after the update (chi^2 of 3 dof each): a glitch screen
    n_old = state.times_s.size - state.folded_fixes  # the active chunks' fixes already used
    scores = W.fix_chi2(extra["residual_m"], carried=carried(psi)[1])[n_old:]
    timings["update_s"] = time.perf_counter() - t_all
    return {"psi": psi, "covariance": cov, "chi2": extra["chi2"], "dof": int(y.size - fi.size), "result": res,
            "state": new, "new_fix_chi2": scores, "lin": lin, "residual_m": extra["residual_m"],
            "prior": spec, "timings_s": timings, "chunks": {"complete": complete, "folded": new.chunk,
                                                           "filtered": len(bounds) - 1 - state.chunk}}
