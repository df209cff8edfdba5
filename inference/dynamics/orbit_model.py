"""What the ensemble forward model and the linearisation share: the Eq. 9 model of one
scenario (seed 000) on one integration grid, with one parameter vector.

Parameter vector (:func:`oed.parameters.model_parameters`, seed 000 Eq. 4 with one thrust
per segment)::

    psi = [x0, y0, z0 (m), vx0, vy0, vz0 (m/s), drag (um/s^2), a1 ... an (um/s^2)]

the initial inertial (GCRF) state at the scenario epoch, the drag magnitude ``a_d`` and
one thrust magnitude per scenario thrust segment (known on/off times,
``scenario.maneuver.segments_s``).  ``drag`` is always present; it is held at its value
when ``maneuver.estimate_drag`` is false.

:class:`OrbitModel` validates the scenario, the measurement times
(:func:`oed.measurements.check_times`: strictly increasing, >= 0), the degree, method and
gravity mode of the step (:func:`inference.dynamics.step.rk_step_function`), builds the
:class:`inference.dynamics.grid.IntegrationGrid` and the Earth-rotation inputs, checks
psi and the process noise, and decides whether the step is compiled
(:func:`inference.dynamics.codegen.compiler_ready`).
"""

from __future__ import annotations

import numpy as np

from inference.dynamics.atmosphere import drag_shape
from inference.dynamics.codegen import compiler_ready
from inference.dynamics.gravity import _check_degree
from inference.dynamics.grid import DEFAULT_STEP_S, integration_grid
from inference.dynamics.step import GRAVITY_MODES, METHODS
from oed.frames import EarthRotation, brahe_epoch, initial_state_eci, thrust_frame_rsw
from oed.measurements import check_times
from oed.parameters import ParameterSet, model_parameters

__all__ = ["OrbitModel", "check_vector"]


def check_vector(value, name: str, n: int, names) -> np.ndarray:
    """``value`` as a finite float vector of length ``n`` (``names`` in the message)."""
    v = np.asarray(value, dtype=float).reshape(-1)
    if v.size != n or not np.all(np.isfinite(v)):
        raise ValueError(f"{name}: expected {n} finite values ({', '.join(names)}), got shape {np.shape(value)}")
    return v


class OrbitModel:
    """The scenario, grid, frame and parameters of one evaluation of the Eq. 9 model.

    Args:
        scenario: :class:`oed.scenario.Scenario` (epoch, orbit, thrust segments).
        measurement_times_s: strictly increasing times (s since the epoch, >= 0).
        degree: gravity degree = order (default ``scenario.inference.gravity_degree``).
        step_s: maximum step in s (default :data:`inference.dynamics.grid.DEFAULT_STEP_S`).
        method: Runge-Kutta tableau, ``"dop853"`` (default), ``"dp5"`` or ``"rk4"``.
        gravity_mode: ``"gauss2"`` (default), ``"mid"`` or ``"stages"``
            (:mod:`inference.dynamics.step`).
        compiled: compile the step to C when a compiler is usable (else CasADi's VM).

    Attributes:
        measurement_times_s: (m,) the times; ``grid``; ``n_segments``; ``rotation``
            (:class:`oed.frames.EarthRotation`); ``frame`` the step's constants, its
            :attr:`~oed.frames.EarthRotation.frame_vector` and the drag-density shape
            (:func:`inference.dynamics.atmosphere.drag_shape`); ``thrust_frame`` (n, 3, 3) the
            planned thrust direction of each segment and its derivatives,
            :func:`oed.frames.thrust_frame_rsw` of the scenario's ``thrust_pitch_deg`` /
            ``thrust_yaw_deg`` (row 0, ``u``, = ``maneuver.thrust_direction_rsw``);
            ``compiled`` whether the step is compiled (False when asked for but no compiler
            is usable).
    """

    def __init__(self, scenario, measurement_times_s, degree=None, step_s=None, method: str = "dop853",
                 gravity_mode: str = "gauss2", compiled: bool = True):
        if not hasattr(scenario, "maneuver") or not hasattr(scenario, "orbit"):
            raise ValueError(f"scenario: expected an oed.scenario.Scenario, got {scenario!r}")
        if method not in METHODS:
            raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
        if gravity_mode not in GRAVITY_MODES:
            raise ValueError(f"gravity_mode: expected one of {', '.join(GRAVITY_MODES)}, got {gravity_mode!r}")
        self.scenario = scenario
        self.method = method
        self.gravity_mode = gravity_mode
        self.degree = _check_degree(scenario.inference.gravity_degree if degree is None else degree)
        self.step_max_s = DEFAULT_STEP_S if step_s is None else step_s
        self.measurement_times_s = check_times(measurement_times_s, "measurement_times_s")
        self.grid = integration_grid(self.measurement_times_s, scenario.maneuver.segments_s, self.step_max_s)
        self.n_segments = scenario.maneuver.n_segments
        self.rotation = EarthRotation.from_epoch(scenario.orbit.epoch)
        self.frame = np.concatenate([self.rotation.frame_vector, drag_shape(scenario)])
        self.thrust_frame = thrust_frame_rsw(scenario.maneuver.thrust_pitch_deg, scenario.maneuver.thrust_yaw_deg)
        self.compiled = bool(compiled) and compiler_ready()

    # ------------------------------------------------------------------ parameters
    @property
    def parameters(self) -> ParameterSet:
        """psi as :class:`oed.parameters.ParameterSet` (drag ``fixed`` when not estimated)."""
        return model_parameters(self.n_segments, self.scenario.maneuver.estimate_drag)

    @property
    def parameter_names(self) -> list[str]:
        """``[x0, y0, z0, vx0, vy0, vz0, drag, a1..an]`` (m, m/s, um/s^2)."""
        return self.parameters.names

    @property
    def n_parameters(self) -> int:
        return 7 + self.n_segments

    def nominal_psi(self) -> np.ndarray:
        """psi with the scenario's initial state, zero drag and the scenario's true thrust
        (zero if none given)."""
        a = self.scenario.maneuver.true_acceleration_um_s2 or (0.0,) * self.n_segments
        return np.concatenate([initial_state_eci(self.scenario.orbit), [0.0], a])

    def aux_vector(self) -> np.ndarray:
        """``[T0, arc (s)]``: TT Julian centuries since J2000 at the epoch (Sun and Moon of
        the candidate effects) and the arc length (their normalised time trends)."""
        import brahe

        e = brahe_epoch(self.scenario.orbit.epoch)
        T0 = (e.jd_as_time_system(brahe.TT) - 2451545.0) / 36525.0
        return np.array([T0, max(self.scenario.maneuver.duration_s, float(self.measurement_times_s[-1]), 1.0)])

    # ------------------------------------------------------------------ checks
    def _check_psi(self, psi, rows: bool) -> np.ndarray:
        """psi as ``(N, p)`` (``rows``) or ``(p,)``, finite."""
        arr = np.asarray(psi, dtype=float)
        p = self.n_parameters
        shape_ok = arr.ndim == 2 and arr.shape[1] == p if rows else arr.ndim <= 1 and arr.size == p
        if not shape_ok:
            want = f"(N, {p})" if rows else f"({p},)"
            raise ValueError(f"psi: expected shape {want} ({', '.join(self.parameter_names)}), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError("psi: expected finite values")
        return arr if rows else arr.reshape(-1)

    @property
    def noise_shape(self) -> tuple[int, int]:
        """Per-evaluation noise array shape ``(K, 3)``: RSW um/s^2 held over each step."""
        return (self.grid.n_steps, 3)

    def _check_noise(self, noise, n: int | None):
        """``None``, or noise of shape ``(n, K, 3)`` (``(K, 3)`` when ``n`` is None), finite."""
        if noise is None:
            return None
        noise = np.asarray(noise, dtype=float)
        want = self.noise_shape if n is None else (n,) + self.noise_shape
        if noise.shape != want:
            what = "(steps, RSW um/s^2)" if n is None else "(members, steps, RSW um/s^2)"
            raise ValueError(f"noise: expected shape {want} {what}, got {noise.shape}")
        if not np.all(np.isfinite(noise)):
            raise ValueError("noise: expected finite values")
        return noise
