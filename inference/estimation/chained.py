"""The measurement covariance of a long arc at linear cost: arcs chained with the covariance
carried across their joins.

The modelling error enters the measured positions as ``R = R_meas + J_n Sigma_n J_n^T``
(seed 000 Sections 5-6; :mod:`inference.estimation.linearized`).  Held densely over the whole
arc, ``J_n`` (3m x 3K) and ``Sigma_n`` (3K x 3K) cost memory and time as the square of the arc:
10 GB at four days.  Here the arc is cut into chunks of :data:`CHAIN_ARC_H` and the modelling
error of one chunk is taken independent of the others' (the empirical covariance of the
orbit's calibration arcs, or the kernels, within each chunk; correlations across a join are
left out).  The orbit carries every chunk's error into the later ones: with ``d_c`` the state
deviation at the start of chunk ``c`` (Tapley, Schutz and Born, "Statistical Orbit
Determination", Sect. 4.9, a Kalman filter whose process and measurement noise are correlated),

    e_c = H_c d_c + J_c n_c + eps_c,        d_{c+1} = Phi_c d_c + M_c n_c,

and the innovations of the Kalman filter over the chunks whiten the residual exactly for this
model (the chain rule of the Gaussian density: ``sum_c |L_c^-1 nu_c|^2 = e^T R^-1 e``):

    S_c = H_c P_c H_c^T + J_c Sigma_c J_c^T + R_meas,c = L_c L_c^T,
    K_c = (Phi_c P_c H_c^T + M_c Sigma_c J_c^T) S_c^-1,
    P_{c+1} = Phi_c P_c Phi_c^T + M_c Sigma_c M_c^T - K_c S_c K_c^T.

The filter's gains do not depend on the data, so the same lower block-triangular map whitens
the residual and every column of the Jacobian at once.  Memory and time are linear in the
number of chunks.  A prefix of the fixes (the arc continuation) is whitened by the same pass
stopped at its last fix (rows are fix-major, in time order, so the prefix of a chunk's factor
is the factor of its prefix).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from inference.noise.empirical import CHAIN_ARC_H, chunk_bounds
from oed.measurements import vector_rows

__all__ = ["CHAIN_ARC_H", "FD_STEP", "chunk_bounds", "ChainedWhitener", "DenseWhitener", "DifferencedJacobian",
           "fix_blocks", "local_covariances", "no_step_noise"]

def no_step_noise(nodes_s) -> np.ndarray:
    """The step covariance of a model without modelling error: zeros, ``(3K, 3K)`` for the
    ``K + 1`` nodes ``nodes_s`` (for :class:`ChainedWhitener` with ``process_noise`` off)."""
    return np.zeros((3 * (len(nodes_s) - 1),) * 2)


def fix_blocks(R_fix_major) -> np.ndarray:
    """``(n, 3, 3)``: each fix's 3x3 diagonal block of a ``(3n, 3n)`` fix-major covariance."""
    n = R_fix_major.shape[0] // 3
    return R_fix_major.reshape(n, 3, n, 3)[np.arange(n), :, np.arange(n), :]


def local_covariances(terms: dict, S_n: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A chunk's ``(J S J^T, M S J^T, M S M^T)`` (fixes fix-major) from its
    :meth:`~inference.dynamics.linearization.Linearization.chunk_terms` and its step covariance
    ``S_n`` (3K x 3K), without forming ``J``: with ``J[a, k] = C Phi_a Psi_k`` for ``k < a``,
    ``S J^T`` column block of a fix is ``(sum_{l < a} S[:, l] Psi_l^T) Phi_a^T C^T`` and ``J V`` row
    block ``C Phi_a sum_{k < a} Psi_k V[k]``: two running sums over the steps, ``O(K (K + m))``
    work per 6 columns instead of the ``O(K^2 m)`` products."""
    H, node, Psi, Phi = terms["H"], terms["node"], terms["Psi"], terms["Phi"]
    K, m = Psi.shape[0], node.size
    Lam = H.reshape(m, 3, 6)
    S = np.asarray(S_n)
    at = [[] for _ in range(K + 1)]  # the fixes at each node
    for j, a in enumerate(node):
        at[a].append(j)
    V = np.zeros((3 * K, 3 * m))   # S J^T
    Z = np.zeros((3 * K, 6))       # sum_{l < a} S[:, l] Psi_l^T
    for a in range(K + 1):
        for j in at[a]:
            V[:, 3 * j:3 * j + 3] = Z @ Lam[j].T
        if a < K:
            Z += S[:, 3 * a:3 * a + 3] @ Psi[a].T
    R = np.empty((3 * m, 3 * m))   # J S J^T
    W = np.zeros((6, 3 * m))       # sum_{k < a} Psi_k V[k]
    for a in range(K + 1):
        for j in at[a]:
            R[3 * j:3 * j + 3] = Lam[j] @ W
        if a < K:
            W += Psi[a] @ V[3 * a:3 * a + 3]
    R += R.T
    R *= 0.5
    Q = Phi @ np.einsum("kij,kjl->il", Psi, Z.reshape(K, 3, 6)) @ Phi.T
    return R, Phi @ W, 0.5 * (Q + Q.T)


class DenseWhitener:
    """``L^-1 X`` with ``L L^T = R`` the dense Cholesky factor (rows in Eq. 3 order); a prefix of
    ``k`` fixes takes the factor of R's prefix rows and columns."""

    def __init__(self, R: np.ndarray, m: int):
        self.R, self.m = R, int(m)
        self._factors: dict = {}

    def factor(self, k: int | None = None) -> np.ndarray:
        """``L`` of the first ``k`` fixes (default all: the factor of R)."""
        k = self.m if k is None else int(k)
        if k not in self._factors:
            rows = vector_rows(self.m, np.arange(k))
            Rk = self.R if k == self.m else self.R[np.ix_(rows, rows)]
            self._factors[k] = scipy.linalg.cholesky(Rk, lower=True)
        return self._factors[k]

    def whiten(self, X, k: int | None = None) -> np.ndarray:
        """Whitened rows of ``X`` (``(3m, q)`` or, for a prefix, ``(3k, q)`` in Eq. 3 order)."""
        return scipy.linalg.solve_triangular(self.factor(k), X, lower=True)


class ChainedWhitener:
    """The Kalman-filter whitening of the chained covariance (module docstring).

    Args:
        lin: the :class:`inference.dynamics.linearization.Linearization` of the arc.
        psi: where its Jacobians are taken.
        step_covariance: ``nodes_s -> Sigma_c`` (3K_c x 3K_c, row ``3k + axis``) of a chunk's step
            grid (given from its first node).
        fix_covariance_m2: ``(m, 3, 3)`` per-fix measurement-noise covariances, m^2.
        chunk_h: the longest chunk, h.
        bounds: the chunks' node indices (default :func:`chunk_bounds` of the grid with
            ``chunk_h``; an in-flight update keeps the campaign's chunks, whatever the prefix).
        start_chunk: the first chunk filtered (a chain resumed after the earlier chunks were
            folded into an information summary, :mod:`inference.estimation.sequential`).
        carried_covariance: ``(6, 6)`` covariance of the state deviation at that chunk's start
            given the earlier chunks' fixes (default zero: the epoch).

    Attributes:
        bounds: the chunks' node indices.
        carried: ``(6, 6)`` covariance of the state deviation after each filtered chunk given
            the fixes up to it.
    """

    def __init__(self, lin, psi, step_covariance, fix_covariance_m2, chunk_h: float = CHAIN_ARC_H, *,
                 bounds=None, start_chunk: int = 0, carried_covariance=None):
        self.m = lin.m
        self.bounds = chunk_bounds(lin.grid.nodes_s, chunk_h) if bounds is None else [int(b) for b in bounds]
        if not (0 <= start_chunk < len(self.bounds) - 1):
            raise ValueError(f"start_chunk: expected a chunk index in [0, {len(self.bounds) - 2}], got {start_chunk}")
        self.start_chunk = int(start_chunk)
        self._args = (lin, np.asarray(psi, dtype=float).copy(), step_covariance,
                      np.asarray(fix_covariance_m2, dtype=float))
        self._filter = []
        # covariance of d_c given the earlier chunks' fixes: zero at the epoch; a resumed chain's is
        # what the chunks before ``start_chunk`` left (:class:`inference.estimation.sequential.ChainState`)
        P = np.zeros((6, 6)) if carried_covariance is None else np.asarray(carried_covariance, dtype=float)
        self.carried = []  # P after each filtered chunk
        self._blocks = []  # each fix's 3x3 block of its chunk's innovation covariance
        for fixes, H, R_loc, C_loc, Q, Phi in self._terms():
            S = R_loc + H @ P @ H.T
            L = scipy.linalg.cholesky(0.5 * (S + S.T), lower=True)
            cross = Phi @ P @ H.T + C_loc  # Cov(d_{c+1}, e_c | earlier chunks)
            gain = scipy.linalg.cho_solve((L, True), cross.T).T
            P = Phi @ P @ Phi.T + Q - gain @ cross.T
            P = 0.5 * (P + P.T)
            self._filter.append((fixes, H, L, gain, Phi))
            self._blocks.append(fix_blocks(S))
            self.carried.append(P)

    @property
    def chunk_fixes(self) -> list[np.ndarray]:
        """The fixes (measurement indices) of each filtered chunk, in time order."""
        return [f[0] for f in self._filter]

    def _terms(self):
        """Per chunk ``(fixes, H, R_loc, C_loc, Q, Phi)``: the local covariance of its fixes (its own
        modelling error plus the measurement noise, fix-major), ``Cov(M n, J n)``, ``M Sigma M^T``
        (:func:`local_covariances`)."""
        lin, psi, step_covariance, cov = self._args
        nodes = lin.grid.nodes_s
        for c, t in enumerate(lin.chunk_terms(psi, self.bounds)):
            if c < self.start_chunk:
                continue
            sl, fixes = t["steps"], t["fixes"]
            S_n = step_covariance(nodes[sl.start:sl.stop + 1] - nodes[sl.start])
            R_loc, C_loc, Q = local_covariances(t, S_n)
            n = fixes.size
            R_loc.reshape(n, 3, n, 3)[np.arange(n), :, np.arange(n), :] += cov[fixes]  # the measurement noise
            yield fixes, t["H"], R_loc, C_loc, Q, t["Phi"]

    def chunk_marginals(self):
        """Per chunk ``(fixes, R_cc)``: the marginal covariance of its fixes (fix-major), their own
        chunk's error, the measurement noise and the earlier chunks' carried by the orbit (a chain
        from the epoch, ``start_chunk`` 0)."""
        P_free = np.zeros((6, 6))
        for fixes, H, R_loc, _, Q, Phi in self._terms():
            yield fixes, R_loc + H @ P_free @ H.T
            P_free = Phi @ P_free @ Phi.T + Q

    def whiten(self, X, k: int | None = None, *, carried=None, states: bool = False):
        """Whitened rows of ``X`` (``(3m, q)`` in Eq. 3 order; for a prefix of ``k`` fixes
        ``(3k, q)``, the Eq. 3 vector of those fixes); out rows fix-major, in time order, of the
        fixes of the chunks from ``start_chunk`` on.

        ``carried`` (``(6, q)``, default zero) is the filter's estimate of ``d`` at the first
        filtered chunk's start given the earlier chunks' rows (a resumed chain); with ``states``
        the estimate after each complete chunk is returned too, ``(z, [d_1, ...])``."""
        X = np.asarray(X, dtype=float)
        vec = X.ndim == 1
        X2 = X[:, None] if vec else X
        k = self.m if k is None else int(k)
        rows_of = X2.shape[0] // 3
        d = np.zeros((6, X2.shape[1])) if carried is None else np.asarray(carried, dtype=float).reshape(6, -1)
        out, after = [], []
        for fixes, H, L, gain, Phi in self._filter:
            fx = fixes[fixes < k]
            if not fx.size:
                break
            r = vector_rows(rows_of, fx, fix_major=True)
            nu = X2[r] - H[: 3 * fx.size] @ d
            out.append(scipy.linalg.solve_triangular(L[: 3 * fx.size, : 3 * fx.size], nu, lower=True))
            if fx.size < fixes.size:
                break
            d = Phi @ d + gain @ nu
            after.append(d[:, 0] if vec else d)
        z = np.vstack(out) if out else np.zeros((0, X2.shape[1]))
        z = z[:, 0] if vec else z
        return (z, after) if states else z

    def fix_chi2(self, residual, carried=None) -> np.ndarray:
        """Each fix's ``nu^T S_jj^-1 nu`` (3 dof) for the fixes of the filtered chunks, in time order:
        its innovation given the earlier chunks' fixes against its block of the chunk's innovation
        covariance (a glitch raises its own fix's score only, where the whitened residual of the
        later fixes of its chunk carries it too)."""
        r = np.asarray(residual, dtype=float).reshape(-1)
        rows_of = r.size // 3
        d = np.zeros(6) if carried is None else np.asarray(carried, dtype=float).reshape(6)
        out = []
        for (fixes, H, L, gain, Phi), blocks in zip(self._filter, self._blocks):
            fx = fixes[fixes < rows_of]
            if not fx.size:
                break
            nu = r[vector_rows(rows_of, fx, fix_major=True)] - H[: 3 * fx.size] @ d
            v = nu.reshape(-1, 3)
            out.append(np.einsum("ji,jik,jk->j", v, np.linalg.inv(blocks[: fx.size]), v))
            if fx.size < fixes.size:
                break
            d = Phi @ d + gain @ nu
        return np.concatenate(out) if out else np.zeros(0)

    def marginal_blocks(self) -> np.ndarray:
        """``(m, 3, 3)``: each fix's 3x3 block of the marginal R (noise plus modelling error), m^2."""
        out = np.zeros((self.m, 3, 3))
        for fixes, R_cc in self.chunk_marginals():
            out[fixes] = fix_blocks(R_cc)
        return out


FD_STEP = 1e-3
"""Half-width of the central differences of :class:`DifferencedJacobian`, in prior sigmas of each
parameter (the whitened columns agree to 1e-4 between 1e-2 and 1e-5)."""


class DifferencedJacobian:
    """``evaluate(psi) -> (positions, J, None)`` like the linearisation's, with ``J`` the central
    differences of the ensemble's propagator (:meth:`inference.dynamics.propagator.ForwardModel.jacobian`,
    the same discrete map to ~1e-5 m over a day).  On a chained arc the variational step's
    Jacobian (the ``gauss2`` gravity held constant in it) is off by 30-45 % of the drag and
    thrust columns' whitened norm: the fit stalled ("no decrease possible" with a Gauss-Newton
    decrement of 0.4) and its error bar came from the wrong columns.  The last pass and the
    error bar use these; ``2 q + 1`` propagations of the positions alone cost less than one
    variational evaluation (:mod:`inference.estimation.linearized`).

    Args:
        lin: the arc's :class:`inference.dynamics.linearization.Linearization` (its degree,
            step, tableau and gravity mode are used).
        scenario, times_s: the scenario and the measurement times.
        free_index: indices of the differentiated parameters (the others' columns are zero).
        scales: their prior sigmas (the differences are :data:`FD_STEP` of them).
        n_names: number of parameters (columns of ``J``).
    """

    def __init__(self, lin, scenario, times_s, free_index, scales, n_names: int):
        from inference.dynamics.propagator import ForwardModel

        self.fm = ForwardModel(scenario, times_s, degree=lin.degree, step_s=lin.step_max_s, compiled=lin.compiled,
                               method=lin.method, gravity_mode=lin.gravity_mode)
        self.fi, self.steps, self.n = np.asarray(free_index), FD_STEP * np.asarray(scales), int(n_names)

    def evaluate(self, psi):
        pos, J = self.fm.jacobian(psi, self.steps, self.fi)
        full = np.zeros((J.shape[0], self.n))
        full[:, self.fi] = J
        return pos, full, None
