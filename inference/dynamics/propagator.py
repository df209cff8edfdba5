"""The forward model ``f(psi)`` of seed 000 (Eq. 5): integrate the Eq. 9 dynamics from a
parameter vector and return the inertial positions at the measurement times, for a whole
ensemble at once.

The parameter vector, grid and frame are those of :class:`inference.dynamics.orbit_model.OrbitModel`
(psi = initial GCRF state, drag, one thrust magnitude per segment, along the segment's
planned direction ``maneuver.thrust_direction_rsw``; grid nodes at every measurement
time and thrust switch, steps <= ``step_s``).  The step is
:func:`inference.dynamics.step.rk_step_function` (default DOP853 at <= 60 s with the
``gauss2`` split gravity), the same discrete map the linearisation
(:mod:`inference.dynamics.linearization`) differentiates.

**Process noise interface.** The noise of Eq. 9 is given per member as an array of shape
``(K, 3)`` (:attr:`noise_shape`): the (radial, along-track, cross-track) acceleration in
um/s^2 held constant over step ``k``, i.e. on ``[t_k, t_k + h_k)`` with
``t_k = noise_times_s()[k]`` and ``h_k = step_lengths_s[k]`` (<= 60 s by default, not all
equal: the steps are shortened to end on measurement times and thrust switches).  It is
rotated to the inertial frame with the state at every Runge-Kutta stage.  What the orbit
responds to is the low-frequency content of the noise (periods of minutes to the orbit
period), so a sampler should supply the *average of the Gaussian-process realisation over
each step*: for the squared-exponential kernel of seed 000 Eq. 10 (scale tau, length L)
the step averages are jointly Gaussian with covariance
``tau^2 / (h_i h_j) * int_i int_j exp(-(t - t')^2 / (2 L^2)) dt dt'``.  Point values
``n(t_k)`` held over a 60-s step would instead give an integrated (velocity) variance
``tau^2 h T`` rather than the GP's ``tau^2 sqrt(2 pi) L T`` (L = 20.7..42.4 s in seed
000 Table 3: 15 % too much along-track, 43 % too little cross-track).

**Speed.** The SX step function is compiled to C once (:mod:`inference.dynamics.codegen`, cached
on disk keyed by the source hash).  The default ``backend="simd"`` vectorises it over 4
members (:mod:`inference.dynamics.simd`) with a C loop over the K steps, on ``threads`` threads;
``backend="casadi"`` compiles the scalar step and ``map``s the member function
(``mapaccum`` of the compiled step over the K steps) over members.  Either way the compiled
code is the step alone, independent of the grid, so one library serves every arc of a
process, and :meth:`ForwardModel.trajectory` runs on the library :meth:`ForwardModel.propagate`
uses.  ``compiled=False`` (or no usable C compiler,
:func:`inference.dynamics.codegen.compiler_ready`) evaluates the same functions in CasADi's
virtual machine (slow at degree 30, fine for tests).

Example:
    >>> from oed.scenario import load_scenario
    >>> from inference.dynamics.propagator import ForwardModel
    >>> s = load_scenario("seed000-example")
    >>> fm = ForwardModel(s, [0.0, 600.0, 1200.0], degree=4, compiled=False)
    >>> fm.parameter_names[:7]
    ['x0', 'y0', 'z0', 'vx0', 'vy0', 'vz0', 'drag']
    >>> fm.propagate(fm.nominal_psi()[None, :]).shape
    (1, 3, 3)
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from inference.dynamics.codegen import compile_functions
from inference.dynamics.forces import CONSTANTS_SIZE
from inference.dynamics.orbit_model import OrbitModel
from inference.dynamics.step import rk_step_function
from oed.results import plain

__all__ = ["ForwardModel", "start_forward_compile"]


def start_forward_compile(degree: int = 30, method: str = "dop853", gravity_mode: str = "gauss2",
                          simd_width: int = 4) -> bool:
    """Start compiling the library of :class:`ForwardModel` (default ``backend="simd"``) in the
    background (:func:`inference.dynamics.codegen.start_compile`), so that a command compiles
    while it does other work; the model built later waits for this build instead of starting one.
    A library recorded for the inputs of its code (:func:`inference.dynamics.simd.simd_inputs`)
    starts nothing and builds no step.

    Returns:
        Whether a build was started (False: no usable compiler, or cached, or under way).
    """
    from inference.dynamics.codegen import compiler_ready, start_compile
    from inference.dynamics.inputs_index import library_for_inputs
    from inference.dynamics.simd import simd_inputs, simd_source

    if not compiler_ready():
        return False
    name = f"thrust_oed_simd{simd_width}_{method}_{gravity_mode}_{degree}"
    inputs = simd_inputs(name, simd_width)
    if library_for_inputs(name, inputs) is not None:
        return False
    step = rk_step_function(degree, method, gravity_mode)
    return start_compile(name, simd_source(step, simd_width), inputs=inputs) is not None


class ForwardModel(OrbitModel):
    """Ensemble forward model of seed 000 (Eqs. 5 and 9) on a fixed-step grid.

    Args:
        scenario: :class:`oed.scenario.Scenario` (epoch, thrust segments).
        measurement_times_s: strictly increasing times (s since the epoch) at which
            positions are returned.
        degree: gravity degree = order (default ``scenario.inference.gravity_degree``).
        step_s: maximum step in s (default :data:`inference.dynamics.grid.DEFAULT_STEP_S`).
        compiled: compile to C and cache on disk (True) or use CasADi's VM (False).
        method: ``"dop853"`` (default), ``"dp5"`` or ``"rk4"``.
        gravity_mode: ``"gauss2"`` (default), ``"mid"`` or ``"stages"``, see
            :mod:`inference.dynamics.step`.
        threads: threads over which members are mapped.
        backend: with ``compiled=True``, ``"simd"`` (default: :mod:`inference.dynamics.simd`,
            ``simd_width`` members per vector, ~4x faster) or ``"casadi"`` (CasADi's
            ``map`` over the member function, a ``mapaccum`` of the compiled scalar step).
            :meth:`trajectory` uses the same compiled library as :meth:`propagate`.
        simd_width: members per SIMD vector (4 = AVX2, 8 = AVX-512).
        verbose: print when a compile runs.
    """

    def __init__(self, scenario, measurement_times_s, degree=None, step_s=None, compiled: bool = True,
                 method: str = "dop853", gravity_mode: str = "gauss2", threads: int = 2, backend: str = "simd",
                 simd_width: int = 4, verbose: bool = False):
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise ValueError(f"threads: expected a positive integer, got {plain(threads)}")
        if backend not in ("simd", "casadi"):
            raise ValueError(f"backend: expected 'simd' or 'casadi', got {backend!r}")
        super().__init__(scenario, measurement_times_s, degree, step_s, method, gravity_mode, compiled)
        self.threads = threads
        self._grid_args = [
            ca.DM(self.grid.step_s[None, :]),
            ca.DM(self.grid.nodes_s[None, :-1]),
            ca.DM(self.grid.thrust_on.T),
            ca.DM(self.thrust_frame[:, 0].T),
            ca.DM(self.frame),
        ]
        self.backend = backend if self.compiled else "casadi"
        self.verbose = verbose
        self.library_path = None
        self.compiled_now = False
        self._simd = None
        self._step_fn = None  # the (compiled) CasADi step of the casadi backend, built when first needed
        self._functions = None  # its member and trajectory functions, likewise
        # what is compiled is the one step only, whose code depends on the degree, the tableau
        # and the gravity mode but not on the grid: every arc, schedule and scenario of a
        # process (and of later runs, from the disk cache) shares one library per backend
        if self.compiled and self.backend == "simd":
            from inference.dynamics.simd import SimdPropagator

            # the step's maker, not the step: a library recorded for the inputs of its code is
            # loaded without building the step symbolically (~1.6 s at degree 30)
            self._simd = SimdPropagator(self._make_step, f"thrust_oed_simd{simd_width}_{self._tag()}", self.grid,
                                        self.frame, self.thrust_frame[:, 0], width=simd_width, threads=threads,
                                        verbose=verbose)
            self.library_path, self.compiled_now = self._simd.library_path, self._simd.compiled_now
        elif self.compiled:
            step = self._make_step()
            (self._step_fn,), self.library_path, self.compiled_now = compile_functions(
                f"thrust_oed_{step.name()}", [step], verbose=verbose)
        self._maps: dict = {}

    # ------------------------------------------------------------------ construction
    def _make_step(self) -> ca.Function:
        return rk_step_function(self.degree, self.method, self.gravity_mode)

    @property
    def _step(self) -> ca.Function:
        """The step the casadi backend maps: the compiled external, or the SX step in the VM."""
        if self._step_fn is None:
            self._step_fn = self._make_step()
        return self._step_fn

    @property
    def _member(self) -> ca.Function:
        if self._functions is None:
            self._functions = self._build()
        return self._functions[0]

    @property
    def _traj(self) -> ca.Function:
        if self._functions is None:
            self._functions = self._build()
        return self._functions[1]

    def _tag(self) -> str:
        return f"{self.method}_{self.gravity_mode}_{self.degree}"

    def _build(self):
        K = self.grid.n_steps
        step = self._step
        psi = ca.MX.sym("psi", self.n_parameters)
        noise = ca.MX.sym("noise_rsw_um_s2", 3, K)
        h = ca.MX.sym("h_s", 1, K)
        t = ca.MX.sym("t_s", 1, K)
        on = ca.MX.sym("thrust_on", self.n_segments, K)
        direction = ca.MX.sym("thrust_direction_rsw", 3, self.n_segments)
        frame = ca.MX.sym("frame", CONSTANTS_SIZE)
        thrust = ca.mtimes(direction, ca.repmat(psi[7:], 1, K) * on)  # (3, K) RSW um/s^2
        acc = step.mapaccum("rk_steps", K)
        X = acc(psi[0:6], h, t, thrust, psi[6], noise, frame)
        traj = ca.horzcat(psi[0:6], X)
        pos = traj[0:3, [int(i) for i in self.grid.measurement_index]]
        args = [psi, noise, h, t, on, direction, frame]
        names = ["psi", "noise_rsw_um_s2", "h_s", "t_s", "thrust_on", "thrust_direction_rsw", "frame"]
        tag = self._tag()
        member = ca.Function(f"member_{tag}", args, [pos], names, ["positions_m"])
        trajf = ca.Function(f"trajectory_{tag}", args, [traj], names, ["states"])
        return member, trajf

    # ------------------------------------------------------------------ properties
    @property
    def step_lengths_s(self) -> np.ndarray:
        """Length of each step (s), (K,)."""
        return self.grid.step_s

    @property
    def grid_s(self) -> np.ndarray:
        """Grid nodes (s since the epoch), (K+1,); the rows of :meth:`trajectory`."""
        return self.grid.nodes_s

    def noise_times_s(self) -> np.ndarray:
        """Start time ``t_k`` (s since the epoch) of each step, (K,): noise row ``k`` acts
        on ``[t_k, t_k + h_k)``."""
        return self.grid.nodes_s[:-1].copy()

    # ------------------------------------------------------------------ evaluation
    def _mapped(self, n: int, shared_noise: bool):
        key = (n, shared_noise)
        if key not in self._maps:
            reduce_in = ([1] if shared_noise else []) + [2, 3, 4, 5, 6]
            self._maps[key] = self._member.map(
                f"ensemble_{n}", "thread", n, reduce_in, [], {"max_num_threads": self.threads})
        return self._maps[key]

    def propagate(self, psi, noise=None, chunk: int = 512) -> np.ndarray:
        """Positions at the measurement times for every member.

        Args:
            psi: ``(N, p)`` parameter rows (see :attr:`parameter_names`; m, m/s, um/s^2).
            noise: ``(N, K, 3)`` RSW process noise in um/s^2 (see :meth:`noise_times_s`)
                or ``None`` for none.
            chunk: members per CasADi call (bounds the memory of the conversion).

        Returns:
            ``(N, m, 3)`` inertial (GCRF) positions in m at :attr:`measurement_times_s`.
        """
        psi = self._check_psi(psi, rows=True)
        n = psi.shape[0]
        noise = self._check_noise(noise, n)
        if not (isinstance(chunk, int) and chunk >= 1):
            raise ValueError(f"chunk: expected a positive integer, got {plain(chunk)}")
        if self._simd is not None:
            out = np.empty((n, self.measurement_times_s.size, 3))
            for a in range(0, n, chunk):
                b = min(n, a + chunk)
                out[a:b] = self._simd.propagate(psi[a:b], None if noise is None else noise[a:b])
            return out
        m, K = self.measurement_times_s.size, self.grid.n_steps
        out = np.empty((n, m, 3))
        zero = ca.DM.zeros(3, K)
        for a in range(0, n, chunk):
            b = min(n, a + chunk)
            f = self._mapped(b - a, noise is None)
            nz = zero if noise is None else noise[a:b].reshape(-1, 3).T
            res = f(psi[a:b].T, nz, *self._grid_args)
            out[a:b] = np.asarray(res).T.reshape(b - a, m, 3)
        return out

    def jacobian(self, psi_row, steps, columns=None) -> tuple[np.ndarray, np.ndarray]:
        """Positions and their central-difference Jacobian in seed 000 Eq. 3 row order, all
        ``2 q + 1`` propagations in one mapped call.

        The derivative of this discrete map itself, where the variational step of
        :mod:`inference.dynamics.linearization` holds the ``gauss2`` Gauss-point gravity constant
        (a relative error of ~1e-6 a step): over days of fixes whitened by a modelling error
        whose span nearly holds the drag and thrust columns, that approximation left 30-45 % of
        their whitened norm (:mod:`inference.estimation.linearized`).

        Args:
            psi_row: ``(p,)`` parameters.
            steps: ``(q,)`` positive half-widths of the differences, units of the parameters.
            columns: the ``q`` parameter indices to differentiate (default all, ``q = p``).

        Returns:
            ``(positions (m, 3) m, J (3m, q))``.
        """
        psi = self._check_psi(psi_row, rows=False)
        cols = np.arange(psi.size) if columns is None else np.asarray(columns, dtype=int).reshape(-1)
        h = np.asarray(steps, dtype=float).reshape(-1)
        if h.shape != cols.shape or not np.all(np.isfinite(h) & (h > 0)):
            raise ValueError(f"steps: expected {cols.size} positive finite half-widths, got {plain(steps)}")
        rows = np.repeat(psi[None, :], 2 * cols.size + 1, axis=0)
        q = np.arange(cols.size)
        rows[1 + q, cols] += h
        rows[1 + cols.size + q, cols] -= h
        out = self.propagate(rows)
        d = (out[1:1 + cols.size] - out[1 + cols.size:]) / (2.0 * h[:, None, None])  # (q, m, 3)
        return out[0], d.transpose(2, 1, 0).reshape(-1, cols.size)

    def trajectory(self, psi_row, noise_row=None) -> np.ndarray:
        """Full-grid inertial states of one member, ``(K+1, 6)`` at :attr:`grid_s`.

        Args:
            psi_row: ``(p,)`` parameters.
            noise_row: ``(K, 3)`` RSW noise in um/s^2, or ``None``.
        """
        psi = self._check_psi(psi_row, rows=False)
        noise = self._check_noise(noise_row, None)
        if self._simd is not None:  # the ensemble's library, its arithmetic, no second compile
            return self._simd.states(psi[None, :], None if noise is None else noise[None])[0]
        nz = ca.DM.zeros(3, self.grid.n_steps) if noise is None else noise.T
        return np.asarray(self._traj(psi, nz, *self._grid_args)).T
