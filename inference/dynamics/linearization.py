"""Trajectory and Jacobians of the measured positions (seed 000 Eqs. 3, 5, 9) with respect
to the base parameters, the candidate-effect parameters and the process noise.

**Model.**  The variational form of the one Runge-Kutta step of
:func:`inference.dynamics.step.rk_step_function` (the discrete map the ensemble integrates:
same tableau, same ``gauss2`` split gravity with the RK4-leg predictor, same grid of
:class:`inference.dynamics.orbit_model.OrbitModel`), plus the dynamics terms of every
registered effect of :mod:`inference.dynamics.effects` when a dynamics effect is selected
(each off at zero parameters).  The measurement-model effects (``measurement_bias``) are
added to the predicted positions.

**Forward-mode sensitivities.**  The step advances the state and its sensitivity matrix
``S_k = dx_k/d[x0, p]`` (``p = [drag, a_1..a_n, theta_dynamics]``),
``S_{k+1} = A_k S_k + [0, B_k]``, and also returns ``A_k = dx_{k+1}/dx_k`` and
``G_k = dx_{k+1}/dn_k``; ``mapaccum`` runs it over the K steps (in towers of at most 512 steps,
:mod:`inference.dynamics.accumulate`: a week's single tower cost 3.5 s to build).  The step is compiled once
to C (:func:`inference.dynamics.codegen.compile_functions`, cached on disk; its code does
not depend on the grid, the epoch or the scenario apart from the number of thrust segments).

**Modelling-error covariance.**  The Gaussian-process noise (Eq. 10, kernels
``scenario.inference.gp_scale_um_s2`` / ``gp_length_s``) enters as its average over each
step (as :class:`inference.estimation.ensemble.StepNoise` samples it); the covariance of two step
averages of the exponentiated-quadratic kernel is exact in closed form
(:meth:`inference.noise.kernels.AxisKernel.step_average_covariance`).  By the discrete chain rule
``dx_i/dn_k = Phi(t_i, t_{k+1}) G_k`` with ``Phi`` the product of the ``A``'s (a backward
recursion, no inverses, no sampling), so the covariance of the measured positions is

    R = sigma^2 I + J_n Sigma_n J_n^T,

``Sigma_n`` is block-diagonal per axis (the kernels), or with ``error_series`` the empirical
covariance of :mod:`inference.noise.empirical`.

**Measurement-vector ordering** (seed 000 Eq. 3): ``[x(t_1..t_m), y(t_1..t_m),
z(t_1..t_m)]``, i.e. row ``axis * m + i`` (:func:`oed.measurements.measurement_vector`).
Noise columns are step-major: column ``3 k + j`` is axis j (R, S, W) of step k, in um/s^2.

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

import casadi as ca
import numpy as np

from inference.dynamics.accumulate import PiecewiseAccumulator
from inference.dynamics.codegen import compile_functions
from inference.dynamics.inputs_index import library_for_inputs, record_inputs
from inference.dynamics.variational_library import (COMPILE_FLAGS, variational_library_of, variational_step,
                                                    with_dynamics_effects)
from inference.dynamics.effects import check_effect_names, get_effect
from inference.dynamics.orbit_model import OrbitModel, check_vector
from inference.dynamics.step import effect_layout
from inference.noise.empirical import scenario_covariance
from inference.noise.kernels import scenario_kernels

__all__ = ["Linearization", "start_linearization_compile"]

NO_SWITCH_S = 1.0e7  # "since_start" of a segment with no observable start, s


def start_linearization_compile(scenario, effects=(), degree=None, harmonics_degree=None, method: str = "dop853",
                                gravity_mode: str = "gauss2") -> bool:
    """Start compiling the step of ``Linearization(scenario, ..., effects, degree, ...)`` in the
    background (:func:`inference.dynamics.codegen.start_compile_functions`): a command compiles
    while it does other work (a calibration, the other model's build), and the model built later
    waits for this build.  Returns whether a build was started."""
    from inference.dynamics.codegen import compiler_ready, start_compile_functions
    from inference.dynamics.gravity import _check_degree

    if not compiler_ready():
        return False
    degree = _check_degree(scenario.inference.gravity_degree if degree is None else degree)
    lib, _, inputs = variational_library_of(degree, method, gravity_mode, effects, scenario.maneuver.n_segments,
                                          harmonics_degree)
    if library_for_inputs(lib, inputs) is not None:
        return False
    step, _ = variational_step(degree, method, gravity_mode, effects, scenario.maneuver.n_segments,
                                harmonics_degree)
    return start_compile_functions(lib, [step], flags=COMPILE_FLAGS) is not None


class Linearization(OrbitModel):
    """Positions at the measurement times and their Jacobians (seed 000 Eqs. 5, 9).

    Args:
        scenario: :class:`oed.scenario.Scenario` (epoch, thrust segments, GP kernels).
        times_s: strictly increasing measurement times (s since the epoch).
        effects: candidate effects whose parameters form ``theta`` (registry names, in
            this order; default none).  When any of them is a dynamics effect, every
            dynamics effect is in the compiled step (zero = off), so any such subset costs
            the same; without one the step carries the base terms only.
        degree: model gravity degree (default ``scenario.inference.gravity_degree``).
        step_s: maximum integration step (default :data:`inference.dynamics.grid.DEFAULT_STEP_S`).
        harmonics_degree: top degree M of the ``gravity_harmonics`` candidate.
        compiled: compile the step to C (cached on disk) or use CasADi's VM.
        method: Runge-Kutta tableau (``"dop853"``, ``"dp5"``, ``"rk4"``).
        gravity_mode: ``"gauss2"`` (default), ``"mid"`` or ``"stages"``.
        verbose: print when a compile runs.

    Attributes:
        parameter_names: psi, ``[x0, y0, z0, vx0, vy0, vz0, drag, a1..an]`` (m, m/s, um/s^2).
        theta_names: ``"<effect>.<parameter>"`` for the selected effects.
        grid: the :class:`inference.dynamics.grid.IntegrationGrid`.
    """

    def __init__(self, scenario, times_s, effects=(), degree=None, step_s=None, harmonics_degree=None,
                 compiled: bool = True, method: str = "dop853", gravity_mode: str = "gauss2",
                 verbose: bool = False):
        self.effects = check_effect_names(effects)
        super().__init__(scenario, times_s, degree, step_s, method, gravity_mode, compiled)
        self.m = self.measurement_times_s.size
        with_effects = with_dynamics_effects(self.effects)
        self.layout, self.q_dyn = effect_layout() if with_effects else ([], 0)
        self._dyn_offset = {n: off for n, off, _ in self.layout}
        self.library_path, self.compiled_now = None, False
        args = (self.degree, self.method, self.gravity_mode, self.effects, self.n_segments, harmonics_degree)
        lib, fname, inputs = variational_library_of(*args) if self.compiled else (None, None, None)
        found = library_for_inputs(lib, inputs) if self.compiled else None
        if found is not None:  # the warm path: no symbolic step
            step, self.library_path = ca.external(fname, str(found)), found
        else:
            step, _ = variational_step(*args)
            if self.compiled:
                (step,), self.library_path, self.compiled_now = compile_functions(lib, [step], flags=COMPILE_FLAGS,
                                                                                  verbose=verbose)
                record_inputs(lib, inputs, self.library_path)
        self._step = step
        self._grid_in = self._step_inputs()
        self._frame_dm = ca.DM(self.frame)
        self._aux = ca.DM(self.aux_vector())
        self._acc = PiecewiseAccumulator(step, "sens_steps", self.grid.n_steps, 2)
        self._measure = self._measurement_functions()
        self._cache: dict = {}

    # ------------------------------------------------------------------ set-up
    def _step_inputs(self) -> list:
        """The per-step inputs ``h, t, on, thrust_frame, frac0, frac_rate, fire0, fire_rate,
        since_start, since_end`` of the step (the planned thrust directions, constant over the
        arc, and the thrust bookkeeping of the candidate effects)."""
        g = self.grid
        seg = self.scenario.maneuver.segments_s
        t0 = g.nodes_s[:-1]
        h = g.step_s
        on = g.thrust_on  # (K, ns)
        frac0 = np.zeros(g.n_steps)
        rate = np.zeros(g.n_steps)
        for j, (a, b) in enumerate(seg):
            sel = on[:, j] > 0
            frac0[sel] = (t0[sel] - a) / (b - a)
            rate[sel] = 1.0 / (b - a)
        any_on = (on.sum(axis=1) > 0).astype(float)
        fire0 = np.concatenate([[0.0], np.cumsum(any_on * h)[:-1]])
        # a firing that starts at the epoch has no observable start time (a late start
        # there is absorbed by the initial state): its start is put far in the past, so
        # the start shift has no effect on it (and a zero sensitivity column)
        pstart = np.stack([t0 - (a if a > 1e-6 else -NO_SWITCH_S) for a, _ in seg], axis=1)
        pend = np.stack([t0 - b for _, b in seg], axis=1)
        return [ca.DM(h[None, :]), ca.DM(t0[None, :]), ca.DM(on.T), ca.DM(self.thrust_frame.reshape(-1)),
                ca.DM(frac0[None, :]), ca.DM(rate[None, :]), ca.DM(fire0[None, :]), ca.DM(any_on[None, :]),
                ca.DM(pstart.T), ca.DM(pend.T)]

    def _measurement_functions(self) -> dict:
        """Per selected measurement effect: ``(positions (3, m), theta) -> (offsets (3, m),
        d offset/d theta (3, q m))`` from the registry's ``measure``."""
        out = {}
        for n in self.effects:
            eff = get_effect(n)
            if eff.kind == "measurement":
                ps, th = ca.SX.sym("position_m", 3), ca.SX.sym("theta", eff.n_parameters)
                e = eff.measure(ps, th)
                out[n] = ca.Function(f"measure_{n}", [ps, th], [e, ca.jacobian(e, th)]).map(self.m)
        return out

    # ------------------------------------------------------------------ names
    @property
    def theta_names(self) -> list[str]:
        return [q for n in self.effects for q in get_effect(n).parameter_set().names]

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

    # ------------------------------------------------------------------ evaluation
    def _check(self, psi, theta):
        psi = self._check_psi(psi, rows=False)
        theta = np.zeros(self.n_theta) if theta is None else check_vector(theta, "theta", self.n_theta,
                                                                          self.theta_names)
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
        noise = self._check_noise(noise, None)
        key = (psi.tobytes(), theta.tobytes(), None if noise is None else noise.tobytes())
        if key in self._cache:
            return self._cache[key]
        K = self.grid.n_steps
        P = 7 + self.n_segments + self.q_dyn
        s0 = np.zeros((6, P))
        s0[:, :6] = np.eye(6)
        nz = ca.DM.zeros(3, K) if noise is None else ca.DM(noise.T)
        res = self._acc(ca.DM(psi[:6]), ca.DM(s0.reshape(-1, order="F")), *self._grid_in, nz,
                        ca.DM(self._p_vector(psi, theta)), self._frame_dm, self._aux)
        X = np.vstack([psi[None, :6], np.asarray(res[0]).T])  # states at nodes 0..K
        S = np.concatenate([s0[None], np.asarray(res[1]).T.reshape(K, P, 6).transpose(0, 2, 1)], axis=0)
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
            if n in self._measure:
                o, j = self._measure[n](pos.T, theta[sl])
                off += np.asarray(o).T
                q = sl.stop - sl.start
                J[:, :, sl] = np.asarray(j).reshape(3, self.m, q).transpose(1, 0, 2)
        return off, J

    def node_sensitivities(self, psi, theta=None):
        """The variational solution at every grid node (the dense form of :meth:`evaluate`).

        Returns:
            ``(X (K+1, 6), S (K+1, 6, P), A (K, 6, 6), G (K, 6, 3))``: the states (m, m/s),
            ``dx/d[x0, p]`` (``P = 7 + n + q_dyn``, columns as :meth:`evaluate`'s psi then
            the dynamics effects), the step Jacobians ``dx_{k+1}/dx_k`` and
            ``dx_{k+1}/dn_k`` (per um/s^2 of RSW noise held over step k).
        """
        psi, theta = self._check(psi, theta)
        return self._run(psi, theta)

    def trajectory(self, psi, theta=None, noise=None) -> np.ndarray:
        """States at every grid node, ``(K+1, 6)`` (m, m/s); ``noise`` (K, 3) RSW um/s^2."""
        psi, theta = self._check(psi, theta)
        return self._run(psi, theta, noise)[0]

    def evaluate(self, psi, theta=None, noise=None):
        """Predicted positions and Jacobians.

        Args:
            psi: ``(7 + n,)`` base parameters (:attr:`parameter_names`).
            theta: ``(q,)`` effect parameters (:attr:`theta_names`), default zeros.
            noise: optional ``(K, 3)`` RSW process noise in um/s^2 (default none).

        Returns:
            ``(positions (m, 3) m, J_psi (3m, 7+n), J_theta (3m, q))`` with rows in seed
            000 Eq. 3 order (:func:`oed.measurements.measurement_vector`).
        """
        psi, theta = self._check(psi, theta)
        X, S, _, _ = self._run(psi, theta, noise)
        idx = self.grid.measurement_index
        pos = X[idx, :3].copy()
        Sm = S[idx, :3, :]  # (m, 3, P)
        n_psi = self.n_parameters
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
        row_at = {int(n): i for i, n in enumerate(idx)}  # node -> measurement (times increase)
        for k in range(K - 1, -1, -1):  # loop over steps (not samples): M_i <- M_i A_k
            if k + 1 in row_at:
                Mrow[row_at[k + 1]] = C
            Jn[:, :, k, :] = Mrow @ G[k]
            Mrow = Mrow @ A[k]
        return np.transpose(Jn, (1, 0, 2, 3)).reshape(3 * self.m, 3 * K)

    def chunk_terms(self, psi, bounds, theta=None):
        """The noise terms of consecutive chunks of the grid, one at a time (a generator), for a
        modelling error that is independent between chunks
        (:class:`inference.estimation.chained.ChainedWhitener`).

        Chunk ``c`` holds the steps ``bounds[c] <= k < bounds[c+1]`` and the fixes whose node lies
        in ``(bounds[c], bounds[c+1]]`` (chunk 0 also the node 0).  With ``d_c`` the state
        deviation at its first node ``b``, a fix's position deviation is ``H_c d_c + J_c n_c`` and
        the deviation at the chunk's last node ``Phi_c d_c + M_c n_c`` (``n_c`` the chunk's step
        noise), where, with ``Phi_k = Phi(node k, b)`` and the step's noise response
        ``Psi_k = Phi_{k+1}^-1 G_k`` (the discrete chain rule, as
        :class:`inference.information.dense.DenseModel`), the fix at node ``a`` has
        ``J[a, k] = C Phi_a Psi_k`` for ``k < a`` (0 after) and ``M_k = Phi_c Psi_k``.

        Args:
            psi, theta: where the Jacobians are taken.
            bounds: increasing node indices from 0 to ``grid.n_steps``.

        Yields:
            dict: ``fixes`` (indices of the measurements), ``steps`` (slice of the steps), ``H``
            ``(3 m_c, 6)`` (rows fix-major ``3 j + axis``), ``node`` (each fix's node from the
            chunk's first, ``(m_c,)``), ``Psi`` ``(K_c, 6, 3)``, ``Phi`` ``(6, 6)``.
        """
        psi, theta = self._check(psi, theta)
        _, _, A, G = self._run(psi, theta)
        idx = self.grid.measurement_index
        for c in range(len(bounds) - 1):
            b0, b1 = int(bounds[c]), int(bounds[c + 1])
            fixes = np.nonzero((idx > b0) & (idx <= b1) | ((idx == 0) & (c == 0)))[0]
            Phis = np.empty((b1 - b0 + 1, 6, 6))
            Phis[0] = np.eye(6)
            for k in range(b0, b1):  # forward: Phi(node k+1, b0)
                Phis[k + 1 - b0] = A[k] @ Phis[k - b0]
            node = idx[fixes] - b0
            yield {"fixes": fixes, "steps": slice(b0, b1), "H": Phis[node, :3].reshape(-1, 6), "node": node,
                   "Psi": np.linalg.solve(Phis[1:], G[b0:b1]), "Phi": Phis[-1]}

    def axis_step_covariances(self) -> list[np.ndarray]:
        """Per-axis (K, K) covariances of the step-averaged GP noise, computed once per
        instance (they depend on the grid and the kernels only, not on psi)."""
        if getattr(self, "_axis_cov", None) is None:
            t0, h = self.grid.nodes_s[:-1], self.grid.step_s
            self._axis_cov = [k.step_average_covariance(t0, h) for k in scenario_kernels(self.scenario)]
        return self._axis_cov

    def step_covariance(self, nodes_s) -> np.ndarray:
        """``Sigma_n`` (3K x 3K, row ``3k + axis``) of the step-averaged modelling error on the step
        grid ``nodes_s`` (any grid: a chunk's of a chained arc): the empirical covariance when the
        scenario sets ``error_series``, else the kernels' (axes independent)."""
        nodes = np.asarray(nodes_s, dtype=float)
        S = scenario_covariance(self.scenario, nodes)
        if S is not None:
            return S
        t0, h, K = nodes[:-1], np.diff(nodes), nodes.size - 1
        out = np.zeros((K, 3, K, 3))
        for j, kern in enumerate(scenario_kernels(self.scenario)):
            out[:, j, :, j] = kern.step_average_covariance(t0, h)
        return out.reshape(3 * K, 3 * K)

    def empirical_covariance(self) -> np.ndarray | None:
        """``Sigma_n`` (3K x 3K, row ``3k + axis``) of the empirical modelling error when the
        scenario sets ``error_series`` (:func:`inference.noise.empirical.scenario_covariance`, once
        per grid), read-only; None: the kernels' (:meth:`axis_step_covariances`)."""
        if not self.grid.n_steps:
            return None
        return scenario_covariance(self.scenario, self.grid.nodes_s)

    def noise_covariance(self, psi, theta=None, sigma_m: float | None = None, *, include_measurement: bool = True,
                         jacobian: np.ndarray | None = None):
        """Covariance of the measured positions, ``R = sigma^2 I + J_n Sigma_n J_n^T`` (3m, 3m), m^2.

        Args:
            psi, theta: where the Jacobians are taken.
            sigma_m: measurement noise per axis (default ``scenario.measurements.sigma_m``).
            include_measurement: add ``sigma^2 I`` (False: the modelling-error part only).
            jacobian: :meth:`noise_jacobian` at ``psi, theta`` if the caller has it already.
        """
        sigma = self.scenario.measurements.sigma_m if sigma_m is None else float(sigma_m)
        if not (sigma >= 0):
            raise ValueError(f"sigma_m: expected a number >= 0, got {sigma:g}")
        R = np.zeros((3 * self.m, 3 * self.m))
        s = self.scenario.inference
        if s.process_noise and self.grid.n_steps:
            Jn = self.noise_jacobian(psi, theta) if jacobian is None else jacobian
            S = self.empirical_covariance()
            if S is not None:
                R += Jn @ S @ Jn.T
            else:
                for j, Sj in enumerate(self.axis_step_covariances()):
                    Jj = Jn[:, j::3]
                    R += Jj @ Sj @ Jj.T
            R = 0.5 * (R + R.T)
        if include_measurement:
            R[np.diag_indices_from(R)] += sigma**2
        return R
