"""The full-dynamics information model: the posterior covariance of seed 000's parameters
for any measurement times, thrust-segment timings and thrust directions, and the gradient
of a design criterion with respect to all of them.

The linearised measurement model about the nominal trajectory (:mod:`inference.information.dense`)
is ``y = H(tau) psi + e`` with ``e ~ N(0, R(tau))``::

    R(tau) = sigma^2 I + W(tau) C W(tau)^T                 (GPS noise + GP modelling error)
    F      = P0^-1 + H^T R^-1 H                            (seed 001 Eq. 6 with a dense R)

where ``W(tau)`` is the Hermite interpolation of the node states, ``C`` their modelling-error
covariance (seed 000 Eq. 10 propagated by the Eq. 9 dynamics), ``H = W D`` with ``D`` the node
sensitivities (initial state and drag from the variational equations, each thrust column from
its segment times and direction) and ``P0`` the moment-matched seed 000 Section 6 prior
(:func:`inference.estimation.priors.prior_spec`).  The criteria are those of the analytic
designer (:func:`oed.design.information.block_criterion`: A, D or one variance).

Gradients.  With ``M = F^-1 E G E^T F^-1`` (``G = I`` for A and the variance, ``(E^T F^-1 E)^-1``
for D), ``Y = R^-1 H`` and ``N = Y M Y^T``, the differential of the criterion is
``dJ = -tr(M dF)`` and ``dF = dH^T Y + Y^T dH - Y^T dR Y``, so per measurement time (its rows
only move) ``dJ/dtau_i = -2 sum_rows(i) [(Y M) . dH - N . (dW C W^T)]``, and per segment
time or direction component only the thrust column moves.  The derivatives of the dynamics
are CasADi's (the variational step); these matrix identities are checked against finite
differences in ``tests/information``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from threadpoolctl import threadpool_limits

from inference.estimation.priors import prior_spec
from inference.information.dense import DenseModel
from oed.design.information import block_criterion
from oed.frames import thrust_frame_rsw
from oed.parameters import is_thrust

__all__ = ["Evaluation", "FullInformationModel"]

SINGLE_THREAD_MAX = 500
"""Measurement counts up to which an evaluation pins BLAS to one thread."""


@dataclass
class Evaluation:
    """A criterion value and its gradients (``None`` when not asked for)."""

    value: float
    covariance: np.ndarray
    d_tau: np.ndarray | None = None
    d_segments: np.ndarray | None = None      # (n, 2) per s
    d_angles: np.ndarray | None = None        # (n, 2) per rad: pitch, yaw


class FullInformationModel:
    """Posterior covariance of the estimated psi on the full dynamics (module docstring).

    Args:
        scenario: :class:`oed.scenario.Scenario`.
        dense: a prebuilt :class:`DenseModel` (default: built from the scenario).
        sigma_m: GPS noise per axis, m (default ``scenario.measurements.sigma_m``).
        modelling_error: include the GP modelling error in R (False: white noise only).

    Attributes:
        names: the estimated parameters (psi without ``drag`` when it is not estimated).
    """

    def __init__(self, scenario, dense: DenseModel | None = None, sigma_m: float | None = None,
                 modelling_error: bool = True, **dense_options):
        self.scenario = scenario
        self.dense = DenseModel(scenario, **dense_options) if dense is None else dense
        sigma = scenario.measurements.sigma_m if sigma_m is None else float(sigma_m)
        if not (np.isfinite(sigma) and sigma > 0):
            raise ValueError(f"sigma_m: expected a positive GPS noise in m, got {sigma:g}")
        self.sigma_m = sigma
        d = self.dense
        spec = prior_spec(scenario, d.nodes_s[:2], d.positions_m[:2], names=d.parameter_names)
        keep = np.array([k != "fixed" for k in spec.kinds])
        self._keep = np.nonzero(keep)[0]
        self.names = [n for n, k in zip(d.parameter_names, keep) if k]
        self.prior_sigma = spec.sigma[keep]
        self.prior_information = np.diag(1.0 / self.prior_sigma**2)
        self.thrust_index = [i for i, n in enumerate(self.names) if is_thrust(n)]
        self._C = None
        if modelling_error and d.state_covariance is not None:
            n6 = 6 * d.nodes_s.size
            self._C = d.state_covariance.reshape(n6, n6)
        man = scenario.maneuver
        self.segments_s = man.segments_s.copy()
        self.angles_deg = man.thrust_angles_deg

    # ------------------------------------------------------------------ pieces
    def _node_sensitivity(self, segments_s, frames, derivatives=False):
        """``D`` (6(N+1), p) and (optionally) the thrust-column derivatives."""
        d = self.dense
        D = d.state_sensitivity[:, :, self._keep].copy()
        out = d.thrust_columns(segments_s, frames[:, 0], derivatives)
        cols = out[0] if derivatives else out
        for j, i in enumerate(self.thrust_index):
            D[:, :, i] = cols[j]
        D = D.reshape(-1, len(self.names))
        return (D, out[1:]) if derivatives else (D, None)

    def _local_interpolation(self, tau, derivative: bool):
        """The interpolation restricted to the node states it uses: ``(W, dW, cols)`` with
        ``W`` (3m, len(cols)) so that ``W x[cols]`` are the positions (``dW`` None unless
        ``derivative``)."""
        out = self.dense.interpolation(tau, derivative=derivative)
        W, dW = out if derivative else (out, None)
        cols = np.unique(W.indices)
        if derivative:
            cols = np.union1d(cols, dW.indices)
        return W[:, cols], (dW[:, cols] if derivative else None), cols

    def measurement_covariance(self, tau_s) -> np.ndarray:
        """``R(tau)`` (3m, 3m), m^2, rows in seed 000 Eq. 3 order."""
        W, _, cols = self._local_interpolation(np.asarray(tau_s, dtype=float).reshape(-1), False)
        return self._measurement_covariance(W, cols)[0]

    def _measurement_covariance(self, W, cols):
        """``(R, W C)`` for the local interpolation ``W`` of the node states ``cols``
        (``W C`` is None without modelling error)."""
        WC = None if self._C is None else W @ self._C[np.ix_(cols, cols)]
        R = np.zeros((W.shape[0],) * 2) if WC is None else (W @ WC.T).T
        R = 0.5 * (R + R.T)
        R[np.diag_indices_from(R)] += self.sigma_m**2
        return R, WC

    def sensitivity(self, tau_s, segments_s=None, angles_deg=None) -> np.ndarray:
        """``H(tau)`` (3m, p): positions per unit of each estimated parameter."""
        seg, U = self._layout(segments_s, angles_deg)
        D, _ = self._node_sensitivity(seg, U)
        W, _, cols = self._local_interpolation(np.asarray(tau_s, dtype=float).reshape(-1), False)
        return W @ D[cols]

    def _layout(self, segments_s, angles_deg):
        """Segments (n, 2) s and the thrust frames ``[u, du/dpitch, du/dyaw]`` (n, 3, 3)."""
        seg = self.segments_s if segments_s is None else np.asarray(segments_s, dtype=float).reshape(-1, 2)
        ang = self.angles_deg if angles_deg is None else np.asarray(angles_deg, dtype=float).reshape(-1, 2)
        n = self.dense.n_segments
        if seg.shape != (n, 2) or ang.shape != (n, 2):
            raise ValueError(f"segments_s / angles_deg: expected ({n}, 2) and ({n}, 2), got {seg.shape} and {ang.shape}")
        for k, (a, b) in enumerate(seg):
            if b - a < self.dense.step_s - 1e-6:
                raise ValueError(
                    f"segment {k + 1}: [{a:g}, {b:g}] s lasts {b - a:g} s, shorter than the integration step "
                    f"{self.dense.step_s:g} s, which cannot resolve it; lengthen the segment or lower the step"
                )
        return seg, thrust_frame_rsw(ang[:, 0], ang[:, 1])

    # ------------------------------------------------------------------ posterior
    def covariance(self, tau_s, segments_s=None, angles_deg=None) -> np.ndarray:
        """Posterior covariance of :attr:`names` (seed 001 Eq. 6 with the dense R)."""
        return self.evaluate(tau_s, segments_s, angles_deg, idx=self.thrust_index, criterion="A").covariance

    def sigma(self, tau_s, segments_s=None, angles_deg=None) -> dict[str, float]:
        """Posterior 1-sigma of each estimated parameter (units of :attr:`names`)."""
        return dict(zip(self.names, np.sqrt(np.diag(self.covariance(tau_s, segments_s, angles_deg))).tolist()))

    def evaluate(self, tau_s, segments_s=None, angles_deg=None, *, idx, criterion: str,
                 gradient: bool = False) -> Evaluation:
        """The criterion on the covariance block ``idx`` (see :meth:`_evaluate`); the dense
        factorisations of up to ~500 measurements run on one BLAS thread (threaded OpenBLAS
        was 15x slower on them on a loaded 2-core machine), larger ones threaded."""
        if np.size(tau_s) > SINGLE_THREAD_MAX:
            return self._evaluate(tau_s, segments_s, angles_deg, idx=idx, criterion=criterion, gradient=gradient)
        with threadpool_limits(1, user_api="blas"):
            return self._evaluate(tau_s, segments_s, angles_deg, idx=idx, criterion=criterion, gradient=gradient)

    def _evaluate(self, tau_s, segments_s=None, angles_deg=None, *, idx, criterion: str,
                  gradient: bool = False) -> Evaluation:
        """The criterion on the covariance block ``idx`` (indices into :attr:`names`).

        Args:
            tau_s: ``(m,)`` measurement times, s.
            segments_s: ``(n, 2)`` thrust-on intervals, s (default the scenario's).
            angles_deg: ``(n, 2)`` thrust pitch and yaw, deg (default the scenario's).
            idx, criterion: the criterion (``"A"``, ``"D"`` or ``"variance"``).
            gradient: also return the derivatives (module docstring); ``d_angles`` per rad.

        Raises:
            ValueError: the information matrix is singular (the parameters are not
                separable by this design).
        """
        tau = np.asarray(tau_s, dtype=float).reshape(-1)
        seg, frames = self._layout(segments_s, angles_deg)
        D, dcols = self._node_sensitivity(seg, frames, derivatives=gradient)
        W, dW, cols = self._local_interpolation(tau, gradient)
        H = W @ D[cols]
        R, WC = self._measurement_covariance(W, cols)
        L = sla.cholesky(R, lower=True)
        Hs = sla.solve_triangular(L, H, lower=True)
        F = self.prior_information + Hs.T @ Hs
        cov = _inverse(F, self.names)
        block = cov[np.ix_(idx, idx)]
        value = block_criterion(block, criterion)
        if not gradient:
            return Evaluation(value, cov)
        E = np.zeros((len(self.names), len(idx)))
        E[idx, np.arange(len(idx))] = 1.0
        Gm = np.linalg.inv(block) if criterion == "D" else np.eye(len(idx))
        CE = cov @ E
        M = CE @ Gm @ CE.T
        Y = sla.solve_triangular(L.T, Hs, lower=False)                    # R^-1 H
        YM = Y @ M
        m = tau.size
        dH = dW @ D[cols]
        g_h = np.einsum("rp,rp->r", YM, dH)
        g = 2.0 * g_h
        if WC is not None:
            Nmat = YM @ Y.T
            dR_half = (dW @ WC.T)                                         # rows of dW C W^T
            g -= 2.0 * np.einsum("rc,rc->r", Nmat, dR_half)
        d_tau = -g.reshape(3, m).sum(axis=0)
        # thrust layout: only the thrust columns of H move
        d_start, d_end, d_dir = dcols
        n = seg.shape[0]
        d_seg = np.zeros((n, 2))
        d_dir_out = np.zeros((n, 3))
        for j, i in enumerate(self.thrust_index):
            ym = YM[:, i]
            d_seg[j, 0] = -2.0 * ym @ (W @ d_start[j].reshape(-1)[cols])
            d_seg[j, 1] = -2.0 * ym @ (W @ d_end[j].reshape(-1)[cols])
            d_dir_out[j] = -2.0 * ym @ (W @ d_dir[j].reshape(-1, 3)[cols])
        d_ang = np.einsum("jc,jkc->jk", d_dir_out, frames[:, 1:])         # per rad of pitch, yaw
        return Evaluation(value, cov, d_tau, d_seg, d_ang)


def _inverse(F: np.ndarray, names) -> np.ndarray:
    """``F^-1`` scaled to unit diagonal first; a singular ``F`` names the parameters."""
    d = np.sqrt(np.diag(F))
    Fs = F / np.outer(d, d)
    w, V = np.linalg.eigh(Fs)
    if w.min() < 1e-13 * w.max():
        weak = V[:, 0]
        named = [f"{n} ({c:+.2f})" for n, c in sorted(zip(names, weak), key=lambda x: -abs(x[1]))[:3]]
        raise ValueError(
            f"the information matrix is singular (condition number {w.max() / max(w.min(), 1e-300):.3g}): "
            f"this design cannot separate {', '.join(named)}"
        )
    return (V / w) @ V.T / np.outer(d, d)
