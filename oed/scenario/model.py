"""The scenario as frozen dataclasses: orbit, spacecraft, maneuver, measurement plan, prior,
design goal, inference and truth settings (built and validated by :mod:`oed.scenario.parse`).

The maneuver gives the thrust-on segments (and their planned thrust directions) whose
acceleration magnitudes are the parameters of seed 001 Eq. 1 (and of seed 000 Eq. 4 with
the initial state); the prior is seed 001 Eq. 8; the measurement plan gives the times of seed 000 Eq. 3.

Units follow the field names: ``_m``, ``_s``, ``_min``, ``_h``, ``_deg``, ``_m_s`` (m/s),
``_um_s2`` (micrometre per second squared).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from datetime import datetime

import numpy as np

from oed.constants import GM_EARTH_M3_S2
from oed.parameters import ParameterSet, design_parameters, model_parameters


class ScenarioError(ValueError):
    """A scenario input is missing, misspelt, of the wrong type or out of range."""


@dataclass(frozen=True)
class Orbit:
    """Initial osculating orbit in the inertial frame (GCRF/EME2000).

    ``semi_major_axis_m`` and angles in degrees; a circular orbit given by ``altitude_km``
    has ``semi_major_axis_m = R_EARTH_M + altitude`` (R = 6378136.3 m, the JGM-3 radius
    that brahe uses), zero eccentricity and ``arg_perigee_deg = 0`` with the argument of
    latitude stored as the mean anomaly.
    """

    epoch: datetime
    semi_major_axis_m: float
    eccentricity: float
    inclination_deg: float
    raan_deg: float
    arg_perigee_deg: float
    mean_anomaly_deg: float

    @property
    def reference_radius_m(self) -> float:
        """Radius r0 of the circular reference orbit used by the linear model (seed 001)."""
        return self.semi_major_axis_m

    @property
    def mean_motion_rad_s(self) -> float:
        """Two-body mean motion ``n = sqrt(GM / a^3)`` (rad/s)."""
        return math.sqrt(GM_EARTH_M3_S2 / self.semi_major_axis_m**3)

    @property
    def period_s(self) -> float:
        """Orbital period ``2 pi / n`` (s)."""
        return 2.0 * math.pi / self.mean_motion_rad_s

    def keplerian(self) -> np.ndarray:
        """``[a_m, e, i_deg, raan_deg, argp_deg, M_deg]`` (brahe's element order)."""
        return np.array(
            [
                self.semi_major_axis_m,
                self.eccentricity,
                self.inclination_deg,
                self.raan_deg,
                self.arg_perigee_deg,
                self.mean_anomaly_deg,
            ]
        )


@dataclass(frozen=True)
class Spacecraft:
    """Mass (kg) with its optional 1-sigma ``mass_sigma_kg``, drag area (m^2) and
    coefficient, SRP area (m^2) and coefficient: the parameters ``[mass, drag_area, Cd,
    srp_area, Cr]`` of the truth propagator, and the mass that turns an estimated
    acceleration into a thrust (:meth:`thrust_mN`)."""

    mass_kg: float = 4.0
    drag_area_m2: float = 0.1
    cd: float = 1.0
    srp_area_m2: float = 0.1
    cr: float = 1.0
    mass_sigma_kg: float = 0.0

    def thrust_mN(self, acceleration_um_s2, sigma_um_s2=0.0) -> tuple[float, float]:
        """Thrust force of an acceleration, ``F = m a``, with its first-order 1-sigma
        ``sigma_F = sqrt((m sigma_a)^2 + (a sigma_m)^2)`` (mass and acceleration independent).

        Args:
            acceleration_um_s2: the acceleration, um/s^2.
            sigma_um_s2: its 1-sigma, um/s^2.

        Returns:
            ``(F, sigma_F)`` in mN (1 kg * 1 um/s^2 = 1e-3 mN).

        Example:
            >>> [round(x, 5) for x in Spacecraft(mass_kg=4.0, mass_sigma_kg=0.1).thrust_mN(25.0, 0.3)]
            [0.1, 0.00277]
        """
        a, sa = float(acceleration_um_s2), float(sigma_um_s2)
        return self.mass_kg * a * 1e-3, math.hypot(self.mass_kg * sa, a * self.mass_sigma_kg) * 1e-3


@dataclass(frozen=True)
class Maneuver:
    """Measurement period ``duration_h`` and thrust-on intervals ``segments_h``.

    One acceleration magnitude is estimated per segment, along the segment's planned
    direction: pitched by ``thrust_pitch_deg[k]`` from along-track toward +R and yawed by
    ``thrust_yaw_deg[k]`` toward +W (:func:`oed.frames.thrust_direction_rsw`; default
    all 0, along-track as in seeds 000 and 001).  Drag (constant along-track magnitude over
    the whole period) is estimated unless ``estimate_drag = false``.

    ``thrust_model = "common"`` (one thruster) adds the common thrust of the firings, its
    linear drift (``thrust_drift``, default on from three firings) and their spread
    (``firing_spread_um_s2``, default estimated) to the results
    (:mod:`inference.estimation.common_thrust`); the default ``"per-firing"`` reports the
    firings only.
    """

    duration_h: float
    segments_h: tuple[tuple[float, float], ...]
    true_acceleration_um_s2: tuple[float, ...] | None = None
    estimate_drag: bool = True
    thrust_pitch_deg: tuple[float, ...] | None = None
    thrust_yaw_deg: tuple[float, ...] | None = None
    thrust_model: str = "per-firing"
    thrust_drift: bool | None = None
    firing_spread_um_s2: float | None = None

    def __post_init__(self):
        n = len(self.segments_h)
        for name in ("thrust_pitch_deg", "thrust_yaw_deg"):
            v = getattr(self, name)
            if v is None:
                object.__setattr__(self, name, (0.0,) * n)
            elif len(v) != n:
                raise ScenarioError(f"maneuver.{name}: expected one angle per segment ({n}), got {len(v)}")

    @property
    def thrust_direction_rsw(self) -> np.ndarray:
        """``(k, 3)`` planned unit thrust direction of each segment, (R, S, W) components
        (:func:`oed.frames.thrust_direction_rsw`)."""
        from oed.frames import (
            thrust_direction_rsw,  # imports CasADi: not at scenario load (the CLI parser)
        )

        return thrust_direction_rsw(self.thrust_pitch_deg, self.thrust_yaw_deg)

    @property
    def along_track(self) -> bool:
        """Whether every segment thrusts along-track (all pitch and yaw angles zero)."""
        return not any(self.thrust_pitch_deg) and not any(self.thrust_yaw_deg)

    @property
    def thrust_angles_deg(self) -> np.ndarray:
        """``(k, 2)`` planned pitch and yaw of each segment, deg."""
        return np.stack([self.thrust_pitch_deg, self.thrust_yaw_deg], axis=1).astype(float).reshape(-1, 2)

    @property
    def duration_s(self) -> float:
        """The measurement period T (s)."""
        return self.duration_h * 3600.0

    @property
    def segments_s(self) -> np.ndarray:
        """``(k, 2)`` thrust-on intervals (s)."""
        return np.asarray(self.segments_h, dtype=float).reshape(-1, 2) * 3600.0

    @property
    def n_segments(self) -> int:
        return len(self.segments_h)


@dataclass(frozen=True)
class MeasurementPlan:
    """Measurement plan: exactly one of ``count`` (uniform, both ends included),
    ``interval_min`` (every interval from t = 0 up to T) or ``times_s`` (explicit)."""

    sigma_m: float
    min_spacing_min: float = 0.0
    count: int | None = None
    interval_min: float | None = None
    times_s: tuple[float, ...] | None = None
    blackout_h: tuple[tuple[float, float], ...] = ()

    @property
    def min_spacing_s(self) -> float:
        return self.min_spacing_min * 60.0

    @property
    def blackout_s(self) -> np.ndarray:
        return np.asarray(self.blackout_h, dtype=float).reshape(-1, 2) * 3600.0


@dataclass(frozen=True)
class Prior:
    """Gaussian prior, 1-sigma, for the linear (seed 001) parameters; ``None`` = no
    prior information on that group.  ``drag_sigma_um_s2`` overrides
    ``acceleration_sigma_um_s2`` for drag only."""

    position_sigma_m: float | None = None
    velocity_sigma_m_s: float | None = None
    acceleration_sigma_um_s2: float | None = None
    drag_sigma_um_s2: float | None = None


CRITERIA = ("A", "D", "variance")
OPTIMIZE = ("measurements", "segments", "both")
DESIGN_MODELS = ("cw", "full")
OUTLIER_ACTIONS = ("flag", "reject")
KERNEL_MODES = ("explicit", "auto", "empirical")
DEFAULT_KERNEL = "empirical"
"""``inference.kernel`` of a scenario that gives neither ``kernel`` nor a ``gp_*`` key: the
empirical covariance of its own orbit, the only one that met the calibration campaign's
targets (docs/validation/monte-carlo.md, "Calibration across orbits"); a scenario with ``gp_*`` keys uses them."""
GP_KEYS = ("gp_scale_um_s2", "gp_length_s", "gp_kernel", "gp_floor_um_s2", "gp_bands", "error_series")
"""The ``[inference]`` keys of the modelling-error kernel (written by ``thrust-oed calibrate
--scenario-kernel fitted``)."""


@dataclass(frozen=True)
class Design:
    """What the designer minimises and the mission constraints on the thrust plan.

    ``criterion``: ``"A"`` (trace), ``"D"`` (log det) or ``"variance"`` (one parameter) of
    the posterior covariance of ``parameters`` (default: all thrust segments).
    Segment-timing constraints apply when segments are optimised.  ``model``: ``"cw"`` (the
    Clohessy-Wiltshire model of seed 001, white GPS noise) or ``"full"`` (the full dynamics
    with the GP modelling error, :mod:`inference.information`); ``optimize_direction``
    (full model) also chooses each segment's thrust pitch and yaw within
    ``max_off_axis_deg`` of along-track.  ``target_sigma_um_s2``: the 1-sigma each thrust must
    reach in flight (:mod:`inference.workflows.inflight`).
    """

    criterion: str = "A"
    parameters: tuple[str, ...] | None = None
    optimize: str = "measurements"
    min_segment_h: float = 0.5
    firing_budget_h: float | None = None
    min_coast_h: float | None = None
    grid_step_s: float = 60.0
    multistart: int = 2
    model: str = "cw"
    optimize_direction: bool = False
    max_off_axis_deg: float = 90.0
    target_sigma_um_s2: float | None = None


@dataclass(frozen=True)
class InferenceSettings:
    """Settings of the full-dynamics inference (seed 000).  Defaults are seed 000's
    Section 6: Gaussian initial position about the first measurement (1-sigma
    ``position_sigma_m``), uniform initial velocity of width ``velocity_width_m_s`` about a
    two-point fit, uniform drag in ``drag_range_um_s2`` and thrust in ``thrust_range_um_s2``;
    Gaussian-process modelling error with seed 000 Table 3's kernels (scale in um/s^2,
    length in s, radial / along-track / cross-track).

    ``kernel`` (default: ``"empirical"`` when no ``gp_*`` key is given, else ``"explicit"``):
    ``"explicit"`` (the ``gp_*`` keys as given, seed 000 Table 3 where absent;
    with ``error_series`` the empirical covariance of that file), ``"auto"`` (no ``gp_*``
    keys: the kernel is calibrated on the scenario's own orbit and epoch, as by ``thrust-oed
    calibrate SCENARIO --error full``, and cached) or ``"empirical"`` (as ``"auto"``, and the
    modelling-error covariance is the calibration arcs' own, every window of the arc over
    twice its length: :mod:`inference.noise.empirical`); both resolved by
    :func:`inference.workflows.auto_kernel.resolve_kernel` before any command uses them."""

    ensemble_size: int = 2500
    seed: int = 0
    kernel: str = "explicit"
    gravity_degree: int = 30
    step_s: float = 60.0
    # drag density: "nrlmsise" (default: exponential in altitude times NRLMSISE-00's variation
    # around and along the reference orbit, inference.dynamics.density_trend), "exponential" (in altitude
    # only; scale height drag_scale_height_km, default from NRLMSISE-00 at the orbit) or
    # "constant" (seed 000 Eq. 9); inference.dynamics.atmosphere
    drag_density: str = "nrlmsise"
    drag_scale_height_km: float | None = None
    position_sigma_m: float = 10.0 / 3.0
    velocity_width_m_s: float = 2.0
    drag_range_um_s2: tuple[float, float] = (0.0, 7.0)
    thrust_range_um_s2: tuple[float, float] = (0.0, 40.0)
    gp_scale_um_s2: tuple[float, float, float] = (6.780, 4.763, 4.788)
    gp_length_s: tuple[float, float, float] = (26.8, 20.7, 42.4)
    gp_kernel: tuple[str, str, str] = ("eq", "eq", "eq")
    gp_floor_um_s2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # low-frequency components of the modelling error (``[[inference.gp_bands]]`` tables:
    # frequency_cpr, length_s, scale_um_s2 = [radial, along-track, cross-track]), written
    # by ``thrust-oed calibrate --error full``; see inference.noise.kernels.Band
    gp_bands: tuple = ()
    # the empirical modelling-error covariance (inference.noise.empirical): an ``.npz`` of the
    # calibration arcs' model error (absolute, or relative to the scenario file); "" = the kernel
    error_series: str = ""
    process_noise: bool = True
    # prior kinds per group, "gaussian" or "uniform" (seed 000 Section 6 defaults); a switch
    # keeps the group's mean and standard deviation (see inference.estimation.priors)
    position_prior: str = "gaussian"
    velocity_prior: str = "uniform"
    drag_prior: str = "uniform"
    thrust_prior: str = "uniform"
    # members propagated per batch by the ensemble inference (bounds memory)
    chunk_size: int = 250
    # glitched fixes (inference.estimation.outliers): flag those above outlier_sigma (equivalent
    # normal sigmas, in the metric of noise plus modelling error), or "reject": remove them and refit
    outliers: str = "flag"
    outlier_sigma: float = 5.0

    def gp_bands_hz(self, orbit: "Orbit") -> tuple:
        """``gp_bands`` as ``(frequency_hz, length_s, scales)`` tuples (cycles per
        revolution of ``orbit`` converted to Hz), the form the process-noise code takes."""
        f_orb = orbit.mean_motion_rad_s / (2.0 * math.pi)
        return tuple((b[0] * f_orb, b[1], tuple(b[2])) for b in self.gp_bands)


@dataclass(frozen=True)
class TruthSettings:
    """High-fidelity truth (brahe) used by ``thrust-oed simulate``: JGM-3 70x70,
    NRLMSISE-00 with static space weather, cannonball SRP with eclipses, Sun and Moon
    (low-precision ephemerides) and the thrust; Gaussian noise of ``noise_sigma_m`` per
    axis (default: the scenario's ``measurements.sigma_m``)."""

    gravity_degree: int = 70
    drag: bool = True
    srp: bool = True
    third_body: tuple[str, ...] = ("sun", "moon")
    f107: float = 150.0
    f107a: float = 150.0
    kp: float = 3.0
    noise_sigma_m: float | None = None
    seed: int = 1


@dataclass(frozen=True)
class Scenario:
    """One validated scenario (see :func:`oed.scenario.load_scenario`).

    Attributes:
        name: the scenario's name.
        orbit, spacecraft, maneuver, measurements, prior, design, inference, truth: the
            tables of the TOML document as dataclasses.
        source: where it came from (a file path, ``builtin:NAME`` or ``<dict>``).
        raw: the validated TOML document (a deep copy), for writing modified scenarios.
    """

    name: str
    orbit: Orbit
    spacecraft: Spacecraft
    maneuver: Maneuver
    measurements: MeasurementPlan
    prior: Prior
    design: Design = field(default_factory=Design)
    inference: InferenceSettings = field(default_factory=InferenceSettings)
    truth: TruthSettings = field(default_factory=TruthSettings)
    source: str = "<dict>"
    raw: dict = field(default_factory=dict, compare=False, repr=False)

    # -- derived quantities used by every command --------------------------------------

    @property
    def design_parameters(self) -> ParameterSet:
        """phi of seed 001 Eq. 1 for this scenario (:func:`oed.parameters.design_parameters`)."""
        return design_parameters(self.maneuver.n_segments, self.maneuver.estimate_drag)

    @property
    def model_parameters(self) -> ParameterSet:
        """psi of seed 000 Eq. 4 for this scenario (:func:`oed.parameters.model_parameters`;
        drag ``fixed`` when ``maneuver.estimate_drag`` is false)."""
        return model_parameters(self.maneuver.n_segments, self.maneuver.estimate_drag)

    def uniform_times_s(self) -> np.ndarray:
        """The schedule the scenario asks for before optimisation.

        ``count``: ``linspace(0, T, count)`` with both ends (seed 001's "Constant" columns);
        ``interval_min``: ``0, dt, 2 dt, ... <= T`` (seed 000: 97 times over 16 h at 10 min);
        ``times_s``: as given.

        Returns:
            ``(m,)`` times in s since the epoch.
        """
        m = self.measurements
        T = self.maneuver.duration_s
        if m.times_s is not None:
            return np.asarray(m.times_s, dtype=float)
        if m.count is not None:
            return np.linspace(0.0, T, m.count)
        dt = m.interval_min * 60.0
        return np.arange(0.0, T + 1e-9 * T, dt)

    @property
    def measurement_count(self) -> int:
        """Number of times in :meth:`uniform_times_s`."""
        return int(self.uniform_times_s().size)

    def replace(self, **changes) -> "Scenario":
        """A copy with the given fields replaced (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)
