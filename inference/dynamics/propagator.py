"""The forward model ``f(psi)`` of seed 000 (Eq. 5): integrate the Eq. 9 dynamics from a
parameter vector and return the inertial positions at the measurement times, for a whole
ensemble at once.

Parameter vector (one row per member), :attr:`ForwardModel.parameter_names`::

    psi = [x0, y0, z0 (m), vx0, vy0, vz0 (m/s), drag (um/s^2), a1 ... an (um/s^2)]

initial inertial (GCRF) state at the scenario epoch, the drag magnitude ``a_d`` and one
thrust magnitude per scenario thrust segment (known on/off times,
``scenario.maneuver.segments_s``).  ``drag`` is always present; fix it to a value when
``maneuver.estimate_drag`` is false.

**Integration grid.** The grid nodes are t = 0, every measurement time and every
thrust-segment start/end up to the last measurement; each interval between consecutive
nodes is cut into ``ceil(dt / step_s)`` equal Runge-Kutta steps (so steps are
<= ``step_s``).  Measurement times are therefore grid nodes (no interpolation error) and
thrust switches fall on step boundaries (the method keeps its order across them).  The
default method is the 8th-order Dormand-Prince tableau (12 stages) at <= 60 s with the
split gravity of :mod:`inference.dynamics.step` (``gauss2``: the degree-3..N terms twice per
step, point mass + J2 at every stage).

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
``backend="casadi"`` compiles the member function (``mapaccum`` over the steps) and
``map``s it over members.  ``compiled=False`` evaluates the same
functions in CasADi's virtual machine (no compiler; slow at degree 30, fine for tests).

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

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from inference.dynamics.codegen import compile_functions
from inference.dynamics.gravity import _check_degree
from inference.dynamics.step import (
    FRAME_SIZE,
    GAUSS_DEGREE,
    GRAVITY_MODES,
    METHODS,
    _gauss_tag,
    rk_step_function,
)
from oed.frames import EarthRotation, initial_state_eci
from oed.parameters import model_parameters

__all__ = ["DEFAULT_STEP_S", "IntegrationGrid", "integration_grid", "ForwardModel"]

DEFAULT_STEP_S = 60.0
"""Default maximum step (s) of the default DOP853 + ``gauss2`` integrator: 0.013 m from
brahe's RKN12(10) degree-30 arc over 16 h (0.06 m at 90 s, 0.28 m at 120 s); see
benchmarks/bench_propagation.py."""

_NODE_TOL_S = 1e-6


@dataclass(frozen=True)
class IntegrationGrid:
    """Fixed-step grid: ``nodes_s`` (K+1,), ``step_s`` (K,), ``thrust_on`` (K, n_seg) of
    0/1 and ``measurement_index`` (m,) = node index of each measurement time."""

    nodes_s: np.ndarray
    step_s: np.ndarray
    thrust_on: np.ndarray
    measurement_index: np.ndarray

    @property
    def n_steps(self) -> int:
        return int(self.step_s.size)


def _as_times(values, name: str) -> np.ndarray:
    try:
        t = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected an array of times in seconds, got {values!r}") from None
    if t.size == 0:
        raise ValueError(f"{name}: expected at least one time")
    if not np.all(np.isfinite(t)):
        raise ValueError(f"{name}: expected finite times in seconds")
    if np.any(t < 0):
        raise ValueError(f"{name}: times must be >= 0 s (since the scenario epoch), got min {t.min()}")
    return t


def integration_grid(measurement_times_s, segments_s, step_s: float) -> IntegrationGrid:
    """Build the fixed-step grid through every measurement time and thrust switch.

    Args:
        measurement_times_s: measurement times (s since the epoch), any order, >= 0.
        segments_s: thrust-on intervals ``(n_seg, 2)`` (s).
        step_s: maximum step (s), > 0.

    Returns:
        :class:`IntegrationGrid` ending at the last measurement time.
    """
    t_meas = _as_times(measurement_times_s, "measurement_times_s")
    if not (isinstance(step_s, (int, float)) and math.isfinite(step_s) and step_s > 0):
        raise ValueError(f"step_s: expected a positive step in seconds, got {step_s!r}")
    seg = np.asarray(segments_s, dtype=float).reshape(-1, 2)
    if not np.all(np.isfinite(seg)) or np.any(seg[:, 1] <= seg[:, 0]):
        raise ValueError(f"segments_s: expected [start, end] pairs with end > start, got {seg.tolist()}")
    t_end = float(t_meas.max())
    cand = np.concatenate([[0.0], t_meas, seg.ravel()])
    cand = np.sort(cand[(cand >= 0.0) & (cand <= t_end)])
    keep = np.concatenate([[True], np.diff(cand) > _NODE_TOL_S])
    key_nodes = cand[keep]
    if key_nodes.size < 2:  # all measurements at t = 0: a zero-length grid
        key_nodes = np.array([0.0, 0.0])
    pieces = [key_nodes[:1]]
    for a, b in zip(key_nodes[:-1], key_nodes[1:]):
        n = max(1, math.ceil((b - a) / step_s - 1e-9))
        pieces.append(np.linspace(a, b, n + 1)[1:])
    nodes = np.concatenate(pieces)
    h = np.diff(nodes)
    mid = 0.5 * (nodes[:-1] + nodes[1:])
    on = ((mid[:, None] >= seg[None, :, 0]) & (mid[:, None] < seg[None, :, 1])).astype(float)
    idx = np.searchsorted(nodes, t_meas - _NODE_TOL_S)
    idx = np.minimum(idx, nodes.size - 1)
    if np.any(np.abs(nodes[idx] - t_meas) > 2 * _NODE_TOL_S):  # pragma: no cover - by construction
        raise RuntimeError("measurement time not on the integration grid")
    for arr in (nodes, h, on, idx):
        arr.setflags(write=False)
    return IntegrationGrid(nodes, h, on, idx)


class ForwardModel:
    """Ensemble forward model of seed 000 (Eqs. 5 and 9) on a fixed-step grid.

    Args:
        scenario: :class:`oed.scenario.Scenario` (epoch, thrust segments).
        measurement_times_s: times (s since the epoch) at which positions are returned.
        degree: gravity degree = order (default ``scenario.inference.gravity_degree``).
        step_s: maximum step in s (default :data:`DEFAULT_STEP_S`).
        compiled: compile to C and cache on disk (True) or use CasADi's VM (False).
        method: ``"dop853"`` (default), ``"dp5"`` or ``"rk4"``.
        gravity_mode: ``"gauss2"`` (default), ``"mid"`` or ``"stages"``, see
            :mod:`inference.dynamics.step`.
        gauss_degree: highest degree evaluated at both Gauss points (``gauss2``);
            ``None`` (default) = all, see :data:`inference.dynamics.step.GAUSS_DEGREE`.
        threads: threads over which members are mapped.
        backend: with ``compiled=True``, ``"simd"`` (default: :mod:`inference.dynamics.simd`,
            ``simd_width`` members per vector, ~4x faster) or ``"casadi"`` (CasADi's
            compiled ``map`` over the scalar member function).  :meth:`trajectory` always
            uses the CasADi function (compiled on first use).
        simd_width: members per SIMD vector (4 = AVX2, 8 = AVX-512).
        verbose: print when a compile runs.
    """

    def __init__(self, scenario, measurement_times_s, degree=None, step_s=None, compiled: bool = True,
                 method: str = "dop853", gravity_mode: str = "gauss2", gauss_degree: int | None = GAUSS_DEGREE,
                 threads: int = 2, backend: str = "simd", simd_width: int = 4, verbose: bool = False):
        if not hasattr(scenario, "maneuver") or not hasattr(scenario, "orbit"):
            raise ValueError(f"scenario: expected an oed.scenario.Scenario, got {scenario!r}")
        degree = scenario.inference.gravity_degree if degree is None else degree
        self.degree = _check_degree(degree)
        self.step_max_s = DEFAULT_STEP_S if step_s is None else step_s
        if gravity_mode not in GRAVITY_MODES:
            raise ValueError(f"gravity_mode: expected one of {', '.join(GRAVITY_MODES)}, got {gravity_mode!r}")
        if not (isinstance(threads, int) and not isinstance(threads, bool) and threads >= 1):
            raise ValueError(f"threads: expected a positive integer, got {threads!r}")
        if method not in METHODS:
            raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
        if gauss_degree is not None and (isinstance(gauss_degree, bool) or not isinstance(gauss_degree, int)
                                         or gauss_degree < 2):
            raise ValueError(f"gauss_degree: expected None or an integer >= 2, got {gauss_degree!r}")
        self.gravity_mode = gravity_mode
        self.method = method
        self.gauss_degree = gauss_degree
        self.threads = threads
        self.scenario = scenario
        self.measurement_times_s = _as_times(measurement_times_s, "measurement_times_s")
        self.grid = integration_grid(self.measurement_times_s, scenario.maneuver.segments_s, self.step_max_s)
        self.n_segments = scenario.maneuver.n_segments
        self.rotation = EarthRotation.from_epoch(scenario.orbit.epoch)
        self._frame = self.rotation.frame_vector
        self._grid_args = [
            ca.DM(self.grid.step_s[None, :]),
            ca.DM(self.grid.nodes_s[None, :-1]),
            ca.DM(self.grid.thrust_on.T),
            ca.DM(self._frame),
        ]
        if backend not in ("simd", "casadi"):
            raise ValueError(f"backend: expected 'simd' or 'casadi', got {backend!r}")
        self.backend = backend if compiled else "casadi"
        self.compiled = bool(compiled)
        self.verbose = verbose
        self.library_path = None
        self.compiled_now = False
        self._simd = None
        member, traj = self._build()
        if compiled and self.backend == "simd":
            from inference.dynamics.simd import SimdPropagator

            self._simd = SimdPropagator(self._step, f"thrust_oed_simd{simd_width}_{self._tag()}", self.grid,
                                        self._frame, width=simd_width, threads=threads, verbose=verbose)
            self.library_path, self.compiled_now = self._simd.library_path, self._simd.compiled_now
        elif compiled:
            (member, traj), self.library_path, self.compiled_now = compile_functions(
                f"thrust_oed_fm_{self._tag()}", [member, traj], verbose=verbose)
        self._member = member
        self._traj = traj
        self._traj_ready = not (compiled and self.backend == "simd")
        self._maps: dict = {}

    # ------------------------------------------------------------------ construction
    def _tag(self) -> str:
        g = _gauss_tag(self.gravity_mode, self.gauss_degree, self.degree)
        return f"{self.method}_{self.gravity_mode}{g}_{self.degree}"

    def _build(self):
        K, p = self.grid.n_steps, self.n_parameters
        step = rk_step_function(self.degree, self.method, self.gravity_mode, self.gauss_degree)
        self._step = step
        psi = ca.MX.sym("psi", p)
        noise = ca.MX.sym("noise_rsw_um_s2", 3, K)
        h = ca.MX.sym("h_s", 1, K)
        t = ca.MX.sym("t_s", 1, K)
        on = ca.MX.sym("thrust_on", self.n_segments, K)
        frame = ca.MX.sym("frame", FRAME_SIZE)
        thrust = ca.mtimes(psi[7:].T, on)  # (1, K) um/s^2
        acc = step.mapaccum("rk_steps", K)
        X = acc(psi[0:6], h, t, thrust, psi[6], noise, frame)
        traj = ca.horzcat(psi[0:6], X)
        pos = traj[0:3, [int(i) for i in self.grid.measurement_index]]
        args = [psi, noise, h, t, on, frame]
        names = ["psi", "noise_rsw_um_s2", "h_s", "t_s", "thrust_on", "frame"]
        tag = self._tag()
        member = ca.Function(f"member_{tag}", args, [pos], names, ["positions_m"])
        trajf = ca.Function(f"trajectory_{tag}", args, [traj], names, ["states"])
        return member, trajf

    # ------------------------------------------------------------------ properties
    @property
    def parameter_names(self) -> list[str]:
        return model_parameters(self.n_segments).names

    @property
    def n_parameters(self) -> int:
        return 7 + self.n_segments

    @property
    def noise_shape(self) -> tuple[int, int]:
        """Per-member noise array shape ``(K, 3)``: RSW um/s^2 held over each step."""
        return (self.grid.n_steps, 3)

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

    def nominal_psi(self) -> np.ndarray:
        """``psi`` with the scenario's initial state, zero drag and the scenario's true
        thrust (zero if none given)."""
        a = self.scenario.maneuver.true_acceleration_um_s2 or (0.0,) * self.n_segments
        return np.concatenate([initial_state_eci(self.scenario.orbit), [0.0], a])

    # ------------------------------------------------------------------ evaluation
    def _check_psi(self, psi) -> np.ndarray:
        psi = np.asarray(psi, dtype=float)
        if psi.ndim != 2 or psi.shape[1] != self.n_parameters:
            raise ValueError(f"psi: expected shape (N, {self.n_parameters}) "
                             f"({', '.join(self.parameter_names)}), got {psi.shape}")
        if not np.all(np.isfinite(psi)):
            raise ValueError("psi: expected finite values")
        return psi

    def _check_noise(self, noise, n: int):
        if noise is None:
            return None
        noise = np.asarray(noise, dtype=float)
        if noise.shape != (n,) + self.noise_shape:
            raise ValueError(f"noise: expected shape ({n}, {self.noise_shape[0]}, 3) "
                             f"(members, steps, RSW um/s^2), got {noise.shape}")
        if not np.all(np.isfinite(noise)):
            raise ValueError("noise: expected finite values")
        return noise

    def _mapped(self, n: int, shared_noise: bool):
        key = (n, shared_noise)
        if key not in self._maps:
            reduce_in = ([1] if shared_noise else []) + [2, 3, 4, 5]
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
            ``(N, m, 3)`` inertial (GCRF) positions in m, measurement order as given.
        """
        psi = self._check_psi(psi)
        n = psi.shape[0]
        noise = self._check_noise(noise, n)
        if not (isinstance(chunk, int) and chunk >= 1):
            raise ValueError(f"chunk: expected a positive integer, got {chunk!r}")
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

    def trajectory(self, psi_row, noise_row=None) -> np.ndarray:
        """Full-grid inertial states of one member, ``(K+1, 6)`` at :attr:`grid_s`.

        Args:
            psi_row: ``(p,)`` parameters.
            noise_row: ``(K, 3)`` RSW noise in um/s^2, or ``None``.
        """
        psi = self._check_psi(np.asarray(psi_row, dtype=float).reshape(1, -1))
        noise = self._check_noise(None if noise_row is None else np.asarray(noise_row)[None], 1)
        nz = ca.DM.zeros(3, self.grid.n_steps) if noise is None else noise[0].T
        if not self._traj_ready:  # simd backend: compile the CasADi trajectory on first use
            (self._traj,), _, _ = compile_functions(f"thrust_oed_traj_{self._tag()}", [self._traj],
                                                    verbose=self.verbose)
            self._traj_ready = True
        return np.asarray(self._traj(psi[0], nz, *self._grid_args)).T
