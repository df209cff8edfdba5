"""The information a plan of fixes gives on the chained model the linearised fit uses: one
formula for the prediction before launch (:mod:`inference.information.chained_prediction`) and
in flight (:mod:`inference.information.remaining_plan`).

With ``Z_j`` the whitened rows of fix ``j`` of the scaled Jacobian ``J S`` (``S`` the scales of
the free parameters; ``J`` the central differences of the propagator,
:class:`~inference.estimation.chained.DifferencedJacobian`), whitened by the Kalman filter over the
chunks of the chained modelling-error covariance
(:class:`~inference.estimation.chained.ChainedWhitener`, from the first chunk not yet folded into
an information summary), the information of the fixes up to time ``t`` is

    F(t) = F0 + sum_{fixes j <= t} Z_j^T Z_j,     C(t) = S F(t)^-1 S      (seed 001 Eq. 6, chained R)

with ``F0`` the prior's information in scaled units plus what the folded chunks hold.  The filter
is causal, so one pass gives ``F(t)`` at every ``t``.

What plans share is computed once: :class:`SharedStepCovariance` gives every chunk of every plan
its step covariance ``Sigma_n``, the empirical one from one computation on the union of the chunks'
step grids (:func:`inference.noise.empirical.coarsen_steps`: exact, ``Sigma = B Sigma_fine B^T``).
"""

from __future__ import annotations

import numpy as np
from threadpoolctl import threadpool_limits

from inference.estimation.chained import ChainedWhitener, DifferencedJacobian
from inference.noise.empirical import SHIFT_S, coarsen_steps, scenario_error_arcs, union_grid
from inference.noise.sliding_moments import MAX_CUT_CELLS

__all__ = ["PlanInformation", "SharedStepCovariance", "chunk_grids", "whitened_rows"]


def chunk_grids(nodes_s, bounds, start_chunk: int = 0) -> list[np.ndarray]:
    """The step grids of the chunks from ``start_chunk`` on, each from its first node (s), as
    :class:`~inference.estimation.chained.ChainedWhitener` asks for their step covariance."""
    nodes = np.asarray(nodes_s, dtype=float)
    return [nodes[b0:b1 + 1] - nodes[b0] for b0, b1 in zip(bounds[start_chunk:-1], bounds[start_chunk + 1:])]


def _key(nodes) -> bytes:
    return np.asarray(nodes, dtype=float).tobytes()


def _off_lattice(nodes) -> int:
    """Nodes off the multiples of the calibration's shift (each cuts a cell of the sliding sums)."""
    r = np.asarray(nodes) / SHIFT_S
    return int(np.count_nonzero(np.abs(r - np.round(r)) > 1e-6))


class SharedStepCovariance:
    """``nodes_s -> Sigma_n`` for the chunk grids of many plans: with the empirical covariance,
    each coarsened from one step covariance on the union of the grids of its group (computed
    when first asked for).

    The empirical covariance (``error_series``) is the mean of products of step averages of
    sampled series, and a step's average is the length-weighted mean of the averages over the
    finer steps it holds, so the coarsening is exact (``Sigma = B Sigma_fine B^T``) when the
    windows are the same: without ``window_s`` (windows as long as the grid) only grids of one
    span share a union, with ``window_s`` only grids within it; a union keeps at most
    ``MAX_CUT_CELLS / 2`` nodes off the calibration's shifts (the fast sliding sums,
    :mod:`inference.noise.sliding_moments`).  The kernels' bands above zero frequency take their
    slowly varying envelope at the step midpoints
    (:meth:`inference.noise.kernels.AxisKernel.step_average_covariance`, relative error ~ (h /
    length)^2 / 12), so a kernel covariance coarsened from finer steps need not be the one of the
    steps themselves: with kernels every grid is computed on its own, as is a grid not registered.

    Args:
        step_covariance: ``nodes_s -> Sigma_n`` (``3K x 3K``), e.g.
            :meth:`inference.dynamics.linearization.Linearization.step_covariance` (it depends on
            the orbit's modelling error, not on the firings).
        grids: the chunk grids (:func:`chunk_grids`) that will be asked for.
        scenario: the scenario whose ``error_series`` (if any) makes the covariance.
    """

    def __init__(self, step_covariance, grids, scenario):
        self._direct = step_covariance
        arcs = scenario_error_arcs(scenario)
        self._groups: list[dict] = []  # each: its span, the union of its grids, their covariance once computed
        self._group_of: dict[bytes, int] = {}
        if arcs is None:  # the kernels: every grid its own (class docstring)
            return
        longest = np.inf if arcs.window_s is None else arcs.window_s + 1e-6
        for g in grids:
            g = np.asarray(g, dtype=float)
            key, span = _key(g), float(g[-1] - g[0])
            if key in self._group_of or span > longest:
                continue
            for i, grp in enumerate(self._groups):
                if arcs.window_s is None and abs(grp["span"] - span) > 1e-6:
                    continue
                fine = union_grid([grp["fine"], g])
                if 2 * _off_lattice(fine) <= MAX_CUT_CELLS:
                    grp["fine"] = fine
                    self._group_of[key] = i
                    break
            else:
                if 2 * _off_lattice(g) <= MAX_CUT_CELLS:
                    self._group_of[key] = len(self._groups)
                    self._groups.append({"span": span, "fine": g, "S": None})

    def __call__(self, nodes_s) -> np.ndarray:
        i = self._group_of.get(_key(nodes_s))
        if i is None:
            return self._direct(nodes_s)
        grp = self._groups[i]
        if grp["S"] is None:
            grp["S"] = self._direct(grp["fine"])
        return coarsen_steps(grp["S"], grp["fine"], nodes_s)


def whitened_rows(lin, scenario, times_s, psi, free_index, scales, fix_covariance_m2, bounds, step_covariance, *,
                  start_chunk: int = 0, carried_covariance=None, carried=None) -> np.ndarray:
    """``Z``: the rows of the scaled Jacobian ``J[:, free] * scales`` at ``psi`` whitened by the
    chained filter (module docstring), ``(3 n, q)`` fix-major for the fixes of the chunks from
    ``start_chunk`` on, in time order.

    Args:
        lin: the :class:`~inference.dynamics.linearization.Linearization` of ``times_s``.
        scenario, times_s: its scenario (the firings) and measurement times, s.
        psi: where the Jacobians and the filter are taken.
        free_index, scales: the free parameters' indices and prior sigmas (the scaled units).
        fix_covariance_m2: ``(m, 3, 3)`` measurement-noise covariances, m^2.
        bounds: the chunks' node indices on ``lin``'s grid.
        step_covariance: ``nodes_s -> Sigma_n`` of a chunk (``no_step_noise`` without modelling
            error; :class:`SharedStepCovariance` for many plans).
        start_chunk, carried_covariance, carried: a chain resumed after folded chunks (the
            filter's covariance ``(6, 6)`` and its estimate ``(6, q)`` for the scaled columns at that
            chunk's start), as :class:`~inference.estimation.chained.ChainedWhitener`.
    """
    fi = np.asarray(free_index, dtype=int)
    dj = DifferencedJacobian(lin, scenario, times_s, fi, scales, len(lin.parameter_names))
    J = dj.evaluate(np.asarray(psi, dtype=float))[1][:, fi] * np.asarray(scales, dtype=float)[None, :]
    # one BLAS thread: the chunks' Cholesky factors (4320 x 4320 for a day of 1-min fixes) took 0.8-1.5 s
    # on one thread against 2.9-3.4 s on two with another job on the 2-core machine (load 3.7), and the
    # week's replan 51 s against 72-79 s (load 4-5), its sigmas unchanged to 4e-10
    with threadpool_limits(1, user_api="blas"):
        W = ChainedWhitener(lin, psi, step_covariance, fix_covariance_m2, bounds=bounds, start_chunk=start_chunk,
                            carried_covariance=carried_covariance)
        return W.whiten(J, carried=carried)


class PlanInformation:
    """``F(t) = F0 + sum_{j: t_j <= t} Z_j^T Z_j`` and ``C(t) = S F(t)^-1 S`` (module docstring).

    Args:
        F0: ``(q, q)`` information before the fixes of ``Z``, scaled units.
        Z: ``(3 n, q)`` whitened rows, fix-major (:func:`whitened_rows`).
        fix_times_s: ``(n,)`` the times of those fixes, s, increasing.
        scales: ``(q,)`` the scaled units of ``F0`` and ``Z``.

    Example:
        >>> info = PlanInformation(np.eye(1), np.ones((6, 1)), [10.0, 20.0], [2.0])
        >>> [float(s) for s in info.sigma([0.0, 15.0, 20.0])[:, 0].round(4)]
        [2.0, 1.0, 0.7559]
    """

    def __init__(self, F0, Z, fix_times_s, scales):
        self.F0 = np.asarray(F0, dtype=float)
        self.scales = np.asarray(scales, dtype=float)
        self.fix_times_s = np.asarray(fix_times_s, dtype=float).reshape(-1)
        q = self.scales.size
        Zf = np.asarray(Z, dtype=float).reshape(-1, 3, q)
        if Zf.shape[0] != self.fix_times_s.size or self.F0.shape != (q, q):
            raise ValueError(f"Z: expected {3 * self.fix_times_s.size} rows of {q} columns and F0 ({q}, {q}), got "
                             f"{np.shape(Z)} and {self.F0.shape}")
        self._cum = np.cumsum(np.einsum("jai,jak->jik", Zf, Zf), axis=0)  # information of the fixes up to each one

    def information(self, t: float | None = None) -> np.ndarray:
        """``F(t)`` (default: every fix), scaled units."""
        j = self.fix_times_s.size if t is None else int(np.searchsorted(self.fix_times_s, t + 1e-6))
        return self.F0 + (self._cum[j - 1] if j > 0 else 0.0)

    def covariance(self, t: float | None = None) -> np.ndarray:
        """``C(t)`` in the parameters' units (default: every fix)."""
        return np.linalg.inv(self.information(t)) * np.outer(self.scales, self.scales)

    def sigma(self, times_s) -> np.ndarray:
        """``(n_t, q)``: the 1-sigma of every free parameter at each of ``times_s``."""
        return np.array([np.sqrt(np.diag(np.linalg.inv(self.information(t)))) * self.scales
                         for t in np.asarray(times_s, dtype=float).reshape(-1)])
