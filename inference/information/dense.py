"""Dense sensitivities of the Eq. 9 model (seed 000) on a design grid, and their Hermite
interpolation to any measurement time.

The full-dynamics designer needs the position sensitivities and the modelling-error
covariance at measurement times that move.  They are computed once, about the nominal
trajectory (the prior mean: the scenario's initial state, zero drag, the scenario's thrust),
on a uniform grid of design nodes ``t_a = a T / N``:

* the state transition matrices ``Phi_a = dx(t_a)/dx0`` and the drag column of the
  variational step (:meth:`inference.dynamics.linearization.Linearization.node_sensitivities`);
* per integration step k the response of the state at a later node to an RSW acceleration
  held over the step, ``dx(t_a)/dn_k = Phi_a Psi_k`` with ``Psi_k = Phi_{k+1}^-1 G_k``
  (``k < k(a)``; the discrete chain rule of the step, seed 000 Eq. 9);
* the state covariance of the Gaussian-process modelling error (seed 000 Eq. 10), averaged
  over each step (:meth:`inference.noise.kernels.AxisKernel.step_average_covariance`)::

      C(t_a, t_b) = Phi_a [ sum_{k < k(a), l < k(b)} Psi_k Sigma_n[k, l] Psi_l^T ] Phi_b^T

  (a two-dimensional cumulative sum; exact for the discrete map, no sampling).

A thrust of magnitude ``a_j`` along the RSW unit vector ``u_j`` over ``[s_j, e_j]`` has the
state sensitivity ``Phi_a sum_{k < k(a)} f_k Psi_k u_j`` with ``f_k`` the fraction of step k
inside the segment, the switches ramped over one step so it is C1 in the switch times
(:meth:`DenseModel.thrust_columns`): the segment times and the direction enter in closed
form, so the designer can move them.

Between nodes the position is the cubic Hermite interpolant of the node positions and
velocities (:func:`hermite_weights`); its relative error is ~(n h)^4 / 384 for mean motion n
and node spacing h (3e-6 at 60 s in LEO), and it is differentiable in the time.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from inference.dynamics.grid import DEFAULT_STEP_S
from inference.dynamics.linearization import Linearization

__all__ = ["MAX_NODES", "MEMORY_FRACTION", "DenseModel", "dense_model_gb", "dense_model_refusal", "hermite_weights"]

MAX_NODES = 1200
"""Largest number of design intervals; longer arcs space the nodes by a multiple of the
integration step (the covariance array holds (6 N)^2 doubles)."""


MEMORY_FRACTION = 0.75
"""Share of the machine's memory the dense full model may plan to hold."""


def dense_model_gb(n_steps: int, empirical: bool) -> float:
    """Peak of :meth:`DenseModel._covariance`, GB: the step-pair array ``(K, 6, K, 6)`` and, for the
    empirical covariance, ``Sigma_n`` and its half product (8 bytes a number)."""
    K = int(n_steps)
    return 8.0 * K * K * (36 + (9 + 18 if empirical else 0)) / 1e9


def dense_model_refusal(scenario, step_s: float | None = None) -> str | None:
    """Why the dense full model of ``scenario`` cannot be held here (None: it can)."""
    step = DEFAULT_STEP_S if step_s is None else float(step_s)
    try:
        _check_memory(scenario, max(1, math.ceil(scenario.maneuver.duration_s / step - 1e-9)))
    except ValueError as exc:
        return str(exc)
    return None


def _check_memory(scenario, n_steps: int) -> None:
    """Refuse, before any work, a full model that cannot fit in this machine's memory."""
    import os

    if not scenario.inference.process_noise:
        return
    need = dense_model_gb(n_steps, bool(scenario.inference.error_series or scenario.inference.kernel == "empirical"))
    try:
        have = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 1e9
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return
    if need > MEMORY_FRACTION * have:
        T_h = scenario.maneuver.duration_s / 3600.0
        fits_h = T_h * math.sqrt(MEMORY_FRACTION * have / need)
        raise ValueError(
            f"the full-dynamics model of the {T_h:g} h arc ({n_steps} steps of inference.step_s) would hold "
            f"~{need:.0f} GB of modelling-error covariance (it grows as the square of the arc), more than "
            f"{100 * MEMORY_FRACTION:g} % of this machine's {have:.0f} GB; arcs up to ~{fits_h:.0f} h fit here. "
            "Design a long campaign on the analytic model (--model cw), or on a shorter arc; `schedule --model "
            "full` predicts such a campaign's plan on the chained covariance instead")


def hermite_weights(s):
    """Cubic Hermite basis at ``s`` in [0, 1] and its derivative in s.

    Returns:
        ``(w (len(s), 4), dw (len(s), 4))``: weights of ``[p_a, h v_a, p_{a+1}, h v_{a+1}]``.
    """
    s = np.asarray(s, dtype=float)
    s2, s3 = s * s, s * s * s
    w = np.stack([2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2], axis=-1)
    dw = np.stack([6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, -6 * s2 + 6 * s, 3 * s2 - 2 * s], axis=-1)
    return w, dw


class DenseModel:
    """Nominal-trajectory sensitivities and modelling-error covariance on design nodes.

    Args:
        scenario: :class:`oed.scenario.Scenario` (orbit, epoch, segments, GP kernels).
        degree: model gravity degree (default ``scenario.inference.gravity_degree``).
        step_s: integration step, s (default :data:`inference.dynamics.grid.DEFAULT_STEP_S`).
        compiled: compile the variational step (cached on disk).

    Attributes:
        nodes_s: ``(N+1,)`` design nodes, s; ``spacing_s`` their spacing; ``step_s`` the
            integration step.
        parameter_names: psi of :class:`~inference.dynamics.linearization.Linearization`.
        state_sensitivity: ``(N+1, 6, 7+n)`` ``dx(t_a)/dpsi`` at the nominal segments.
        state_covariance: ``(N+1, 6, N+1, 6)`` the modelling-error covariance of the states
            (m, m/s), or ``None`` when ``inference.process_noise`` is off.
    """

    def __init__(self, scenario, degree=None, step_s: float | None = None, compiled: bool = True):
        T = scenario.maneuver.duration_s
        step = DEFAULT_STEP_S if step_s is None else float(step_s)
        if not (step > 0):
            raise ValueError(f"step_s: expected a positive step, got {step:g}")
        n_int = max(1, math.ceil(T / step - 1e-9))
        _check_memory(scenario, n_int)
        stride = max(1, math.ceil(n_int / MAX_NODES))
        N = max(1, math.ceil(n_int / stride))
        self.scenario = scenario
        self.step_s = step
        self.T_s = T
        self.nodes_s = np.linspace(0.0, T, N + 1)
        self.spacing_s = T / N
        self.lin = Linearization(scenario, self.nodes_s, degree=degree, step_s=step, compiled=compiled)
        self.parameter_names = self.lin.parameter_names
        self.n_segments = self.lin.n_segments
        psi = self.lin.nominal_psi()
        self.nominal_psi = psi
        X, S, _A, G = self.lin.node_sensitivities(psi)
        grid = self.lin.grid
        self._node = np.asarray(grid.measurement_index, dtype=int)       # grid node of each design node
        n_psi = self.lin.n_parameters
        self.state_sensitivity = S[self._node][:, :, :n_psi]
        self.positions_m = X[self._node, :3]
        self._Phi = S[self._node][:, :, :6]                              # (N+1, 6, 6)
        # Psi_k = Phi(t_{k+1})^-1 G_k: the response of the states to the step-k acceleration
        self._Psi = np.linalg.solve(S[1:, :, :6], G)                     # (K, 6, 3)
        self._t0 = grid.nodes_s[:-1]
        self._h = grid.step_s
        self.state_covariance = self._covariance() if scenario.inference.process_noise else None

    # ------------------------------------------------------------------ covariance
    def _covariance(self) -> np.ndarray:
        """``C(t_a, t_b)`` of the module docstring, ``(N+1, 6, N+1, 6)``."""
        Psi = self._Psi
        K = Psi.shape[0]
        S = self.lin.empirical_covariance()
        if S is not None:  # the empirical covariance (inference.noise.empirical)
            T = np.einsum("kai,kilj->kalj", Psi, S.reshape(K, 3, K, 3), optimize=True)
            B = np.einsum("kalj,lbj->kalb", T, Psi, optimize=True)
        else:
            B = np.zeros((K, 6, K, 6))
            for j, Sj in enumerate(self.lin.axis_step_covariances()):
                B += np.einsum("kl,ka,lb->kalb", Sj, Psi[:, :, j], Psi[:, :, j], optimize=True)
        np.cumsum(B, axis=0, out=B)
        np.cumsum(B, axis=2, out=B)
        g = self._node
        Q = np.zeros((g.size, 6, g.size, 6))
        has = g > 0                                                       # node 0: no noise yet
        gi = g[has] - 1
        Q[np.ix_(has, np.arange(6), has, np.arange(6))] = B[np.ix_(gi, np.arange(6), gi, np.arange(6))]
        del B
        C = np.einsum("aij,ajbk,blk->aibl", self._Phi, Q, self._Phi, optimize=True)
        return 0.5 * (C + C.transpose(2, 3, 0, 1))

    # ------------------------------------------------------------------ thrust columns
    def _fractions(self, start_s: float, end_s: float):
        """Fraction of each integration step inside ``[start, end]`` and its derivatives.

        The switches are ramps of one integration step ``e`` centred on the switch times,
        so the fractions are C1 in them (a sharp switch makes the criterion kink wherever
        a switch crosses a grid node, and an optimum sitting on a node then stalls IPOPT):
        the thrust-on time before ``t`` is ``L(t - start) - L(t - end)`` with ``L(x) = 0``,
        ``(x + e/2)^2 / 2e`` or ``x`` below, inside and above ``|x| < e/2``.  Away from the
        switches, and summed over the ramp, the fractions are the exact overlaps.  A firing that
        starts at the epoch switches on sharply (there is no thrust before t = 0 to ramp).
        """
        t0, h, e = self._t0, self._h, self.step_s

        def ramp(x):  # L(x) and its derivative H(x)
            inside = np.abs(x) < 0.5 * e
            L = np.where(x >= 0.5 * e, x, np.where(inside, (x + 0.5 * e) ** 2 / (2 * e), 0.0))
            H = np.where(x >= 0.5 * e, 1.0, np.where(inside, (x + 0.5 * e) / e, 0.0))
            return L, H

        def sharp(x):  # a firing from the epoch on: nothing before t = 0 to ramp
            return np.maximum(x, 0.0), (x > 0).astype(float)

        on = sharp if start_s <= 0.0 else ramp
        La1, Ha1 = on(t0 + h - start_s)
        La0, Ha0 = on(t0 - start_s)
        Lb1, Hb1 = ramp(t0 + h - end_s)
        Lb0, Hb0 = ramp(t0 - end_s)
        f = ((La1 - La0) - (Lb1 - Lb0)) / h
        return f, -(Ha1 - Ha0) / h, (Hb1 - Hb0) / h

    def _accumulate(self, weights: np.ndarray, direction_rsw: np.ndarray) -> np.ndarray:
        """``Phi_a sum_{k < k(a)} w_k Psi_k u`` at the design nodes, ``(N+1, 6)``."""
        v = weights[:, None] * (self._Psi @ direction_rsw)                # (K, 6)
        cum = np.concatenate([np.zeros((1, 6)), np.cumsum(v, axis=0)])   # at grid nodes
        return np.einsum("aij,aj->ai", self._Phi, cum[self._node])

    def thrust_columns(self, segments_s, directions_rsw, derivatives: bool = False):
        """State sensitivities to each segment's thrust magnitude (um/s^2).

        Args:
            segments_s: ``(n, 2)`` thrust-on intervals, s.
            directions_rsw: ``(n, 3)`` unit thrust directions in (R, S, W).
            derivatives: also return the derivatives with respect to the start and end times
                (per s) and to each RSW component of the direction.

        Returns:
            ``cols (n, N+1, 6)``; with ``derivatives`` also ``d_start, d_end (n, N+1, 6)`` and
            ``d_dir (n, N+1, 6, 3)``.
        """
        seg = np.asarray(segments_s, dtype=float).reshape(-1, 2)
        U = np.asarray(directions_rsw, dtype=float).reshape(-1, 3)
        cols, da, db, du = [], [], [], []
        for (a, b), u in zip(seg, U):
            f, fa, fb = self._fractions(a, b)
            cols.append(self._accumulate(f, u))
            if derivatives:
                da.append(self._accumulate(fa, u))
                db.append(self._accumulate(fb, u))
                du.append(np.stack([self._accumulate(f, e) for e in np.eye(3)], axis=-1))
        if not derivatives:
            return np.array(cols)
        return np.array(cols), np.array(da), np.array(db), np.array(du)

    # ------------------------------------------------------------------ interpolation
    def interpolation(self, tau_s, derivative: bool = False):
        """Sparse maps from the stacked node states to the positions at ``tau_s``.

        Rows follow seed 000 Eq. 3 (:func:`oed.measurements.measurement_vector`): row
        ``axis * m + i``; columns ``6 a + state``.

        Returns:
            ``W (3m, 6(N+1))`` and, with ``derivative``, ``dW`` (the derivative of each row
            with respect to its own measurement time, per s).
        """
        tau = np.asarray(tau_s, dtype=float).reshape(-1)
        if tau.size and (tau.min() < -1e-3 or tau.max() > self.T_s + 1e-3):  # 1 ms: optimiser rounding
            raise ValueError(f"tau_s: expected times in [0, {self.T_s:g}] s, got [{tau.min():g}, {tau.max():g}]")
        x = np.clip(tau, 0.0, self.T_s) / self.spacing_s
        a = np.minimum(np.floor(x).astype(int), self.nodes_s.size - 2)
        w, dw = hermite_weights(x - a)
        h = self.spacing_s
        m = tau.size
        scale = np.array([1.0, h, 1.0, h])
        offsets = np.array([0, 3, 6, 9])                                  # position / velocity of a, a+1
        def build(weights):
            rows, cols, vals = [], [], []
            for axis in range(3):
                r = np.repeat(axis * m + np.arange(m), 4)
                c = (6 * a[:, None] + offsets[None, :] + axis).ravel()
                rows.append(r)
                cols.append(c)
                vals.append((weights * scale).ravel())
            return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                                 shape=(3 * m, 6 * self.nodes_s.size))
        W = build(w)
        return (W, build(dw / h)) if derivative else W
