"""Independent "measured" data: a high-fidelity truth trajectory propagated with brahe.

This is the stand-in for the GMAT simulation of seed 000, Section 4 ("high-fidelity model"):
JGM-3 gravity to degree/order 70, NRLMSISE-00 drag with static space weather
(F10.7 = F10.7a = 150, Kp = 3, Section 6), cannonball solar radiation pressure with conical
eclipses, Sun and Moon point masses (brahe's low-precision analytic ephemerides: no
network), and the thrust along the along-track unit vector of Eq. 11 of seed 000,
u = h_hat x r_hat with h = r x v from the inertial state.  It is never used by the
inference itself (that uses the low-fidelity model of Eq. 9).

Measurements are the true GCRF positions plus independent Gaussian noise per axis
(Eqs. 5-6 of seed 000).

Python API::

    truth = simulate_truth(load_scenario("seed000-example"))
    truth.measured_positions_m      # (97, 3) noisy GCRF positions, m
    truth.mean_along_track_drag_um_s2

Every force can be switched off or perturbed with :class:`ForceToggles` so that tests and
studies can hide or add effects (SRP area-to-mass, thrust misalignment, a constant RTN
acceleration, drag scale...).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from oed.constants import UM_S2

if TYPE_CHECKING:  # pragma: no cover
    from oed.scenario import Scenario

__all__ = [
    "ForceToggles",
    "TruthResult",
    "simulate_truth",
    "load_times_file",
    "kp_to_ap",
    "along_track_unit",
    "default_propagation_config",
    "brahe_epoch",
    "initial_state_gcrf",
    "rtn_basis",
    "write_truth_outputs",
    "plot_truth",
]

# Kp (0, 0+, 1-, 1o, ..., 9) -> ap, the standard conversion table
_AP_TABLE = np.array(
    [0, 2, 3, 4, 5, 6, 7, 9, 12, 15, 18, 22, 27, 32, 39, 48, 56, 67, 80, 94, 111, 132, 154, 179, 207, 236, 300, 400],
    dtype=float,
)


def kp_to_ap(kp: float) -> float:
    """The 3-hourly ap index for a Kp value (standard table, linear between thirds).

    Args:
        kp: planetary Kp index, 0..9.

    Returns:
        ap (Kp = 3 gives 15).
    """
    if not 0.0 <= kp <= 9.0:
        raise ValueError(f"kp: expected 0..9, got {kp}")
    # the table runs 0o, 0+, 1-, 1o, 1+, ..., 9-, 9o: steps of 1/3 from 0 to 9 (28 entries)
    grid = np.arange(_AP_TABLE.size) / 3.0
    return float(np.interp(kp, grid, _AP_TABLE))


# --------------------------------------------------------------------------------------
# geometry shared with the inference: Eq. 11 of seed 000
# --------------------------------------------------------------------------------------


def rtn_basis(r_m: np.ndarray, v_m_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Radial, along-track and cross-track unit vectors from inertial r and v.

    Along-track is t_hat = h_hat x r_hat with h = r x v (Eq. 11 of seed 000), so it is
    perpendicular to r (not the velocity direction) and in the orbit plane.  The rows of
    :func:`oed.frames.rsw_basis`.

    Args:
        r_m: (..., 3) inertial position, m.
        v_m_s: (..., 3) inertial velocity, m/s.

    Returns:
        (r_hat, t_hat, n_hat), each (..., 3).
    """
    from oed.frames import rsw_basis

    B = rsw_basis(r_m, v_m_s)
    return B[..., 0, :], B[..., 1, :], B[..., 2, :]


def along_track_unit(r_m: np.ndarray, v_m_s: np.ndarray) -> np.ndarray:
    """u = h_hat x r_hat (Eq. 11 of seed 000); shapes as in :func:`rtn_basis`."""
    return rtn_basis(r_m, v_m_s)[1]


# --------------------------------------------------------------------------------------
# force toggles
# --------------------------------------------------------------------------------------

_DRAG_MODELS = ("nrlmsise00", "harris_priester")


@dataclass(frozen=True)
class ForceToggles:
    """What the truth propagator includes.  Defaults are seed 000's high-fidelity model.

    Attributes:
        gravity_degree: JGM-3 spherical-harmonic degree (and order unless ``gravity_order``);
            0 or 1 means point-mass gravity.
        gravity_order: order, default = degree.
        drag: atmospheric drag on/off.
        drag_model: ``"nrlmsise00"`` (static space weather) or ``"harris_priester"``.
        drag_scale: multiplies Cd (1 = the scenario's spacecraft).
        srp: cannonball solar radiation pressure with eclipses on/off.
        eclipse: ``"conical"``, ``"cylindrical"`` or ``"none"``.
        extra_srp_area_to_mass_m2_kg: added to the SRP area-to-mass ratio (m^2/kg), e.g. an
            unmodelled solar panel; applies even when ``srp`` is off.
        sun, moon: third-body point masses (low-precision ephemerides).
        relativity: brahe's relativistic correction.
        thrust: the scenario's thrust on/off.
        thrust_scale: multiplies every segment's acceleration.
        thrust_pitch_deg: constant in-plane misalignment, rotating the thrust from the
            along-track direction toward radial (deg).
        thrust_yaw_deg: constant out-of-plane misalignment, toward the orbit normal (deg).
        extra_acceleration_rtn_um_s2: constant (radial, along-track, cross-track)
            acceleration over the whole arc, um/s^2 (an unmodelled force).
        thrust_start_offset_s, thrust_end_offset_s: every segment starts / ends this much
            later than planned (s; negative = earlier): a thrust timing error.
        thrust_drift_frac: the thrust changes linearly over each segment,
            ``a_k (1 + d (tau - 1/2))`` with tau the elapsed fraction of the (flown)
            segment (a_k stays the segment mean).
        thrust_mass_depletion_per_h: propellant use, ``a_k / (1 - q t_f)`` with q = mdot/m0
            (1/h) and t_f the cumulative firing time (a_k is the initial acceleration).
        measurement_bias_m: constant (x, y, z) GCRF offset added to every measured
            position, m (a measurement-model error; the states are unaffected).
        sun_gm_scale, moon_gm_scale: multiply the Sun's / Moon's tidal acceleration when
            ``sun`` / ``moon`` is on (a test device to hide a stronger third body; the
            extra ``(scale - 1)`` part is brahe's low-precision ``accel_third_body_*``
            applied through the control input).
    """

    gravity_degree: int = 70
    gravity_order: int | None = None
    drag: bool = True
    drag_model: str = "nrlmsise00"
    drag_scale: float = 1.0
    srp: bool = True
    eclipse: str = "conical"
    extra_srp_area_to_mass_m2_kg: float = 0.0
    sun: bool = True
    moon: bool = True
    relativity: bool = False
    thrust: bool = True
    thrust_scale: float = 1.0
    thrust_pitch_deg: float = 0.0
    thrust_yaw_deg: float = 0.0
    extra_acceleration_rtn_um_s2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    thrust_start_offset_s: float = 0.0
    thrust_end_offset_s: float = 0.0
    thrust_drift_frac: float = 0.0
    thrust_mass_depletion_per_h: float = 0.0
    measurement_bias_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sun_gm_scale: float = 1.0
    moon_gm_scale: float = 1.0

    def __post_init__(self):
        if self.gravity_degree < 0 or self.gravity_degree > 70:
            raise ValueError(f"gravity_degree: JGM-3 has degrees 0..70, got {self.gravity_degree}")
        order = self.order
        if order < 0 or order > self.gravity_degree:
            raise ValueError(f"gravity_order: expected 0..{self.gravity_degree}, got {order}")
        if self.drag_model not in _DRAG_MODELS:
            raise ValueError(f"drag_model: expected one of {', '.join(_DRAG_MODELS)}, got {self.drag_model!r}")
        if self.eclipse not in ("conical", "cylindrical", "none"):
            raise ValueError(f"eclipse: expected 'conical', 'cylindrical' or 'none', got {self.eclipse!r}")
        if self.drag_scale < 0 or self.extra_srp_area_to_mass_m2_kg < 0:
            raise ValueError("drag_scale and extra_srp_area_to_mass_m2_kg must be non-negative")
        if len(self.extra_acceleration_rtn_um_s2) != 3:
            raise ValueError("extra_acceleration_rtn_um_s2: expected 3 numbers (R, T, N)")
        if len(self.measurement_bias_m) != 3:
            raise ValueError("measurement_bias_m: expected 3 numbers (x, y, z), m")
        if not -1.0 < self.thrust_drift_frac * 0.5 < 1.0:
            raise ValueError(f"thrust_drift_frac: expected |d| < 2, got {self.thrust_drift_frac}")
        if self.thrust_mass_depletion_per_h < 0:
            raise ValueError(f"thrust_mass_depletion_per_h: expected >= 0, got {self.thrust_mass_depletion_per_h}")

    @property
    def order(self) -> int:
        return self.gravity_degree if self.gravity_order is None else self.gravity_order

    @classmethod
    def from_scenario(cls, scenario: "Scenario", **changes) -> "ForceToggles":
        """The scenario's ``[truth]`` settings (degree, drag, srp, third bodies), then ``changes``."""
        t = scenario.truth
        base = cls(
            gravity_degree=t.gravity_degree,
            drag=t.drag,
            srp=t.srp,
            sun="sun" in t.third_body,
            moon="moon" in t.third_body,
        )
        return dataclasses.replace(base, **changes)

    def replace(self, **changes) -> "ForceToggles":
        return dataclasses.replace(self, **changes)


# --------------------------------------------------------------------------------------
# result
# --------------------------------------------------------------------------------------


@dataclass
class TruthResult:
    """A simulated truth trajectory and its noisy measurements.

    Attributes:
        scenario_name: the scenario's name.
        epoch: UTC epoch the times count from.
        initial_state: (6,) GCRF position (m) and velocity (m/s) at t = 0.
        times_s: (m,) measurement times, s since the epoch.
        states: (m, 6) noise-free GCRF states at the measurement times (m, m/s).
        measured_positions_m: (m, 3) positions plus noise (Eqs. 5-6 of seed 000), m.
        noise_sigma_m: per-axis 1-sigma noise, m.
        seed: seed of ``numpy.random.default_rng`` that drew the noise.
        segments_s: (k, 2) thrust-on intervals, s.
        accelerations_um_s2: (k,) along-track thrust acceleration per segment as flown
            (after ``thrust_scale``; zeros with thrust off), um/s^2.
        forces: the :class:`ForceToggles` used.
        duration_s: the maneuver length T, s.
        dense_times_s, dense_states: a finer sampling of the trajectory (s; m, m/s).
        drag_along_track_um_s2: (n,) along-track drag deceleration at ``dense_times_s``
            (positive = opposing the along-track direction), um/s^2.
        mean_along_track_drag_um_s2: its average over [0, T] (trapezoid rule): the "true
            average atmospheric drag acceleration" of seed 000, Section 7.
        mean_drag_magnitude_um_s2: average of |a_drag| over [0, T].
        runtime_s: wall time of the propagation.
    """

    scenario_name: str
    epoch: datetime
    initial_state: np.ndarray
    times_s: np.ndarray
    states: np.ndarray
    measured_positions_m: np.ndarray
    noise_sigma_m: float
    seed: int
    segments_s: np.ndarray
    accelerations_um_s2: np.ndarray
    forces: ForceToggles
    duration_s: float
    dense_times_s: np.ndarray
    dense_states: np.ndarray
    drag_along_track_um_s2: np.ndarray
    mean_along_track_drag_um_s2: float
    mean_drag_magnitude_um_s2: float
    runtime_s: float = 0.0
    space_weather: dict = field(default_factory=dict)

    @property
    def positions_m(self) -> np.ndarray:
        """(m, 3) noise-free positions, m."""
        return self.states[:, :3]

    def measurements(self):
        """The noisy positions as :class:`oed.measurements.MeasuredPositions`."""
        from oed.measurements import MeasuredPositions

        return MeasuredPositions(self.times_s.copy(), self.measured_positions_m.copy(), f"truth:{self.scenario_name}", self.epoch)

    def to_json_dict(self) -> dict:
        return {
            "scenario": self.scenario_name,
            "epoch": self.epoch.strftime("%Y-%m-%dT%H:%M:%S.%fZ"),
            "frame": "GCRF",
            "initial_state": {
                "position_m": self.initial_state[:3],
                "velocity_m_s": self.initial_state[3:],
            },
            "duration_s": self.duration_s,
            "segments_s": self.segments_s,
            "true_acceleration_um_s2": self.accelerations_um_s2,
            "true_mean_along_track_drag_um_s2": self.mean_along_track_drag_um_s2,
            "true_mean_drag_magnitude_um_s2": self.mean_drag_magnitude_um_s2,
            "drag_average_note": "along-track component (-a_drag . u, u = h_hat x r_hat, Eq. 11 of seed 000) "
            "of the NRLMSISE-00 drag the truth model applies, averaged over [0, T]",
            "noise_sigma_m": self.noise_sigma_m,
            "seed": self.seed,
            "forces": dataclasses.asdict(self.forces),
            "space_weather": self.space_weather,
            "measurement_count": int(self.times_s.size),
            "times_s": self.times_s,
            "positions_m": self.positions_m,
            "velocities_m_s": self.states[:, 3:],
            "runtime_s": self.runtime_s,
        }


# --------------------------------------------------------------------------------------
# brahe set-up
# --------------------------------------------------------------------------------------

_EOP_READY = False
_SPACE_WEATHER: tuple | None = None


def _init_brahe(f107: float, f107a: float, kp: float) -> dict:
    """Initialise EOP (bundled data) and the static space-weather provider (once per values)."""
    global _EOP_READY, _SPACE_WEATHER
    import brahe

    if not _EOP_READY:
        brahe.initialize_eop()
        _EOP_READY = True
    ap = kp_to_ap(kp)
    key = (float(f107), float(f107a), float(kp), ap)
    if _SPACE_WEATHER != key:
        brahe.set_global_space_weather_provider(
            brahe.StaticSpaceWeatherProvider.from_values(kp=float(kp), ap=ap, f107=float(f107), f107a=float(f107a), s=100)
        )
        _SPACE_WEATHER = key
    return {"f107_sfu": f107, "f107a_sfu": f107a, "kp": kp, "ap": ap}


def brahe_epoch(dt: datetime):
    """A brahe UTC ``Epoch`` from a timezone-aware (or naive = UTC) datetime
    (:func:`oed.frames.brahe_epoch`)."""
    from oed.frames import brahe_epoch as _epoch

    return _epoch(dt if dt.tzinfo is not None else dt.replace(tzinfo=timezone.utc))


def initial_state_gcrf(scenario: "Scenario") -> np.ndarray:
    """(6,) GCRF state from the scenario's osculating elements
    (:func:`oed.frames.initial_state_eci`)."""
    from oed.frames import initial_state_eci

    return initial_state_eci(scenario.orbit)


def default_propagation_config():
    """The truth integrator: RKF78 with abs_tol 1e-10, rel_tol 1e-13.

    Measured with brahe 1.8 on this machine (two-body + the thrust of Eq. 11, 16 h, against
    an independent scipy DOP853 integration at rtol 1e-13): RKF78 at these tolerances
    agrees to 5 cm.  Not the default DP54: at its default tolerances (abs 1e-8, rel 1e-10)
    brahe's DP54 applies a ``control_input`` acceleration ~9 % too strongly (a constant
    acceleration over 2 h displaces the orbit by 1.09x the correct amount; RK4, RKF45,
    RKF78, RKN1210 and DP54 at tight tolerances give 1.000).  Not RKN1210 with drag: it
    disagrees by ~3 m over 16 h with drag on, RKF78 and RKF45 agree to 2 cm.  Tighter
    RKF78 tolerances (1e-12/1e-15) are worse (2.6 m), presumably round-off.
    """
    import brahe as bh

    return (
        bh.NumericalPropagationConfig.with_method(bh.IntegrationMethod.RKF78).with_abs_tol(1e-10).with_rel_tol(1e-13)
    )


def _force_config(forces: ForceToggles, params: np.ndarray):
    import brahe as bh

    P = bh.ParameterSource.parameter_index
    kw: dict[str, Any] = {"mass": P(0)}
    if forces.gravity_degree <= 1:
        kw["gravity"] = bh.GravityConfiguration.point_mass()
    else:
        kw["gravity"] = bh.GravityConfiguration(
            degree=forces.gravity_degree, order=forces.order, model_type=bh.GravityModelType.JGM3
        )
    if forces.drag and forces.drag_scale > 0:
        model = bh.AtmosphericModel.NRLMSISE00 if forces.drag_model == "nrlmsise00" else bh.AtmosphericModel.HARRIS_PRIESTER
        kw["drag"] = bh.DragConfiguration(model=model, area=P(1), cd=P(2))
    if params[3] > 0:
        eclipse = {"conical": bh.EclipseModel.CONICAL, "cylindrical": bh.EclipseModel.CYLINDRICAL, "none": bh.EclipseModel.NONE}[
            forces.eclipse
        ]
        kw["srp"] = bh.SolarRadiationPressureConfiguration(area=P(3), cr=P(4), eclipse_model=eclipse)
    bodies = []
    if forces.sun:
        bodies.append(bh.ThirdBodyConfiguration(bh.ThirdBody.SUN, ephemeris_source=bh.EphemerisSource.LowPrecision))
    if forces.moon:
        bodies.append(bh.ThirdBodyConfiguration(bh.ThirdBody.MOON, ephemeris_source=bh.EphemerisSource.LowPrecision))
    if bodies:
        kw["third_body"] = bodies
    if forces.relativity:
        kw["relativity"] = True
    return bh.ForceModelConfig(**kw)


def _make_control(segments_s: np.ndarray, accel_m_s2: np.ndarray, forces: ForceToggles, epoch=None):
    """The thrust (Eq. 11 of seed 000, plus optional misalignment and a constant RTN term)
    as brahe's ``control_input(t, x, p) -> 6-vector`` (t in s since the epoch)."""
    # flown segments (thrust timing offsets applied) and the firing time before each
    flown = [(float(a) + forces.thrust_start_offset_s, float(b) + forces.thrust_end_offset_s) for a, b in segments_s]
    fired_before = np.concatenate([[0.0], np.cumsum([b - a for a, b in flown])[:-1]])
    seg = [(a, b, float(acc), float(f0)) for (a, b), acc, f0 in zip(flown, accel_m_s2, fired_before) if acc != 0.0]
    drift = float(forces.thrust_drift_frac)
    q_mass = float(forces.thrust_mass_depletion_per_h) / 3600.0
    cp, sp = math.cos(math.radians(forces.thrust_pitch_deg)), math.sin(math.radians(forces.thrust_pitch_deg))
    cy, sy = math.cos(math.radians(forces.thrust_yaw_deg)), math.sin(math.radians(forces.thrust_yaw_deg))
    # thrust direction in (R, T, N) components
    u_rtn = np.array([cy * sp, cy * cp, sy])
    extra = np.asarray(forces.extra_acceleration_rtn_um_s2, dtype=float) * UM_S2
    has_extra = bool(np.any(extra != 0.0))
    bodies = []
    if epoch is not None:
        import brahe as bh

        if forces.sun and forces.sun_gm_scale != 1.0:
            bodies.append((bh.accel_third_body_sun, forces.sun_gm_scale - 1.0))
        if forces.moon and forces.moon_gm_scale != 1.0:
            bodies.append((bh.accel_third_body_moon, forces.moon_gm_scale - 1.0))
    if not seg and not has_extra and not bodies:
        return None

    def control(t, x, p):
        mag = 0.0
        for a, b, acc, f0 in seg:
            if a <= t < b:
                mag = acc
                if drift:
                    mag *= 1.0 + drift * ((t - a) / (b - a) - 0.5)
                if q_mass:
                    mag /= 1.0 - q_mass * (f0 + t - a)
                break
        out = np.zeros(6)
        for fn, k in bodies:
            out[3:] += k * np.asarray(fn(epoch + float(t), np.asarray(x[:3], dtype=float)), dtype=float)
        if mag == 0.0 and not has_extra:
            return out
        r = x[:3]
        v = x[3:6]
        r_hat = r / math.sqrt(r @ r)
        h = np.cross(r, v)
        n_hat = h / math.sqrt(h @ h)
        t_hat = np.cross(n_hat, r_hat)
        comp = mag * u_rtn + extra
        out[3:] += comp[0] * r_hat + comp[1] * t_hat + comp[2] * n_hat
        return out

    return control


def _drag_samples(epoch, times_s: np.ndarray, states: np.ndarray, mass_kg: float, area_m2: float, cd: float, model: str):
    """Drag acceleration vectors (m/s^2) the truth model applies at the given states:
    a_drag = -0.5 rho Cd A/m |v_rel| v_rel with v_rel the velocity relative to the rotating
    atmosphere (brahe.accel_drag with the ECI->ECEF rotation) and rho from NRLMSISE-00
    (brahe.density_nrlmsise00) or Harris-Priester."""
    import brahe as bh

    out = np.empty((times_s.size, 3))
    for i, (t, x) in enumerate(zip(times_s, states)):
        e = epoch + float(t)
        R = bh.rotation_eci_to_ecef(e)
        if model == "nrlmsise00":
            rho = bh.density_nrlmsise00(e, R @ x[:3])
        else:
            r_sun = bh.sun_position(e)
            rho = bh.density_harris_priester(x[:3], r_sun)
        out[i] = bh.accel_drag(x, rho, mass_kg, area_m2, cd, R)
    return out


# --------------------------------------------------------------------------------------
# the simulator
# --------------------------------------------------------------------------------------


def simulate_truth(
    scenario: "Scenario",
    times_s=None,
    seed: int | None = None,
    include: ForceToggles | dict | None = None,
    *,
    accelerations_um_s2=None,
    noise_sigma_m: float | None = None,
    initial_state=None,
    dense_step_s: float = 10.0,
    propagation_config=None,
) -> TruthResult:
    """Propagate the high-fidelity truth (seed 000, Section 4) and draw noisy measurements.

    Args:
        scenario: orbit (initial osculating elements, epoch), spacecraft
            ([mass, drag_area, Cd, srp_area, Cr]), maneuver (segments, true accelerations)
            and measurement plan.
        times_s: measurement times, s since the epoch; default ``scenario.uniform_times_s()``.
        seed: seed for the measurement noise; default ``scenario.truth.seed``.
        include: :class:`ForceToggles` (or a dict of its fields applied on top of the
            scenario's ``[truth]`` settings); default the scenario's truth settings.
        accelerations_um_s2: per-segment thrust acceleration, um/s^2; default
            ``scenario.maneuver.true_acceleration_um_s2``.
        noise_sigma_m: per-axis noise, m; default ``truth.noise_sigma_m`` or
            ``measurements.sigma_m``.  Zero gives noise-free measurements.
        initial_state: (6,) GCRF state at t = 0 (m, m/s); default from the orbit elements.
        dense_step_s: spacing of the dense samples used for the drag average and figure, s.
        propagation_config: a ``brahe.NumericalPropagationConfig``; default
            :func:`default_propagation_config` (RKF78, abs 1e-10, rel 1e-13).

    Returns:
        :class:`TruthResult`.

    Example:
        >>> truth = simulate_truth(load_scenario("seed000-example"))        # doctest: +SKIP
        >>> truth.measured_positions_m.shape, round(truth.mean_along_track_drag_um_s2, 2)
        ((97, 3), 2.25)
    """
    import brahe as bh

    t_start = time.perf_counter()
    if include is None:
        forces = ForceToggles.from_scenario(scenario)
    elif isinstance(include, dict):
        forces = ForceToggles.from_scenario(scenario, **include)
    elif isinstance(include, ForceToggles):
        forces = include
    else:
        raise TypeError(f"include: expected ForceToggles or dict, got {type(include).__name__}")

    T = scenario.maneuver.duration_s
    times = scenario.uniform_times_s() if times_s is None else np.asarray(times_s, dtype=float).reshape(-1)
    if times.size == 0:
        raise ValueError("times_s: no measurement times")
    if not np.all(np.isfinite(times)) or np.any(times < 0):
        raise ValueError("times_s: times must be finite and >= 0 s")
    if np.any(np.diff(times) <= 0):
        raise ValueError("times_s: times must be strictly increasing")
    seed = scenario.truth.seed if seed is None else int(seed)
    sigma = noise_sigma_m
    if sigma is None:
        sigma = scenario.truth.noise_sigma_m if scenario.truth.noise_sigma_m is not None else scenario.measurements.sigma_m
    sigma = float(sigma)
    if sigma < 0:
        raise ValueError(f"noise_sigma_m: expected >= 0, got {sigma}")

    segments = scenario.maneuver.segments_s
    if accelerations_um_s2 is None:
        accelerations_um_s2 = scenario.maneuver.true_acceleration_um_s2
        if accelerations_um_s2 is None:
            raise ValueError(
                f"scenario '{scenario.name}': maneuver.true_acceleration_um_s2 is not set; the truth "
                "simulation needs the acceleration of each segment"
            )
    acc = np.asarray(accelerations_um_s2, dtype=float).reshape(-1)
    if acc.size != segments.shape[0]:
        raise ValueError(f"accelerations_um_s2: expected {segments.shape[0]} values (one per segment), got {acc.size}")
    acc_flown = acc * forces.thrust_scale if forces.thrust else np.zeros_like(acc)

    sw = scenario.truth
    space_weather = _init_brahe(sw.f107, sw.f107a, sw.kp)
    epoch = brahe_epoch(scenario.orbit.epoch)
    x0 = initial_state_gcrf(scenario) if initial_state is None else np.asarray(initial_state, dtype=float).reshape(6)

    sc = scenario.spacecraft
    srp_area = (sc.srp_area_m2 if forces.srp else 0.0) + forces.extra_srp_area_to_mass_m2_kg * sc.mass_kg
    cd = sc.cd * forces.drag_scale
    params = np.array([sc.mass_kg, sc.drag_area_m2, cd, srp_area, sc.cr], dtype=float)
    fconf = _force_config(forces, params)
    pconf = default_propagation_config() if propagation_config is None else propagation_config
    control = _make_control(segments, acc_flown * UM_S2, forces, epoch)
    kwargs = {"control_input": control} if control is not None else {}
    prop = bh.NumericalOrbitPropagator(epoch, x0, pconf, fconf, params, **kwargs)

    # stop exactly at every thrust switch (the integrator never steps across one) and at
    # every measurement time (measured states are integrator outputs, not interpolants)
    t_end = max(T, float(times[-1]))
    flown = segments + np.array([forces.thrust_start_offset_s, forces.thrust_end_offset_s])[None, :]
    if np.any(flown[:, 1] <= flown[:, 0]):
        raise ValueError("thrust_start_offset_s / thrust_end_offset_s: a segment would end before it starts")
    fire_total_h = float(np.sum(flown[:, 1] - flown[:, 0])) / 3600.0
    if forces.thrust_mass_depletion_per_h * fire_total_h >= 0.5:
        raise ValueError("thrust_mass_depletion_per_h: more than half the mass would be used")
    switches = {float(v) for v in flown.reshape(-1) if 0.0 < v < t_end}
    stops = sorted(switches | {float(t) for t in times if t > 0.0} | {t_end})
    at_stop = {0.0: x0.copy()}
    for s in stops:
        prop.propagate_to(epoch + s)
        at_stop[s] = np.asarray(prop.current_state(), dtype=float)[:6]
    states = np.array([at_stop[float(t)] for t in times])

    def state_at(t: float) -> np.ndarray:
        if float(t) in at_stop:
            return at_stop[float(t)].copy()
        return np.asarray(prop.state(epoch + float(t)), dtype=float)[:6]

    rng = np.random.default_rng(seed)
    noise = rng.normal(0.0, 1.0, size=(times.size, 3)) * sigma
    measured = states[:, :3] + noise + np.asarray(forces.measurement_bias_m, dtype=float)[None, :]

    n_dense = max(2, int(math.ceil(T / dense_step_s)) + 1)
    dense_t = np.linspace(0.0, T, n_dense)
    dense_x = np.array([state_at(t) for t in dense_t])
    if forces.drag and forces.drag_scale > 0:
        a_drag = _drag_samples(epoch, dense_t, dense_x, sc.mass_kg, sc.drag_area_m2, cd, forces.drag_model)
        u = along_track_unit(dense_x[:, :3], dense_x[:, 3:])
        along = -np.sum(a_drag * u, axis=1) / UM_S2
        mag = np.linalg.norm(a_drag, axis=1) / UM_S2
        mean_along = float(np.trapezoid(along, dense_t) / T)
        mean_mag = float(np.trapezoid(mag, dense_t) / T)
    else:
        along = np.zeros(n_dense)
        mean_along = mean_mag = 0.0

    return TruthResult(
        scenario_name=scenario.name,
        epoch=scenario.orbit.epoch,
        initial_state=x0,
        times_s=times,
        states=states,
        measured_positions_m=measured,
        noise_sigma_m=sigma,
        seed=seed,
        segments_s=segments,
        accelerations_um_s2=acc_flown,
        forces=forces,
        duration_s=T,
        dense_times_s=dense_t,
        dense_states=dense_x,
        drag_along_track_um_s2=along,
        mean_along_track_drag_um_s2=mean_along,
        mean_drag_magnitude_um_s2=mean_mag,
        runtime_s=time.perf_counter() - t_start,
        space_weather=space_weather,
    )


# --------------------------------------------------------------------------------------
# schedules and outputs
# --------------------------------------------------------------------------------------


def _find_key(obj: Any, key: str, depth: int = 0):
    if depth > 4:
        return None
    if isinstance(obj, dict):
        if key in obj:
            return obj[key]
        for v in obj.values():
            found = _find_key(v, key, depth + 1)
            if found is not None:
                return found
    return None


def load_times_file(path: str | Path, scenario: "Scenario | None" = None) -> np.ndarray:
    """Measurement times from a schedule file.

    Args:
        path: a JSON result (e.g. a ``design`` command's ``result.json``) holding a
            ``measurement_times_s`` list (top level or nested), or a text/CSV file with one
            time in seconds per line (an optional ``time_s`` header; further columns ignored).
        scenario: when given, times must lie in the maneuver [0, T].

    Returns:
        (m,) times, s, strictly increasing.

    Raises:
        ValueError: naming the file (and the line for text files).
    """
    import json

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"schedule file {path}: no such file")
    text = path.read_text()
    if text.lstrip().startswith(("{", "[")):
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path}: not valid JSON: {exc}") from None
        raw = data if isinstance(data, list) else _find_key(data, "measurement_times_s")
        if raw is None:
            raise ValueError(f"{path}: no 'measurement_times_s' list in this JSON file")
        try:
            times = np.asarray(raw, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise ValueError(f"{path}: measurement_times_s must be a list of numbers") from None
        where = [f"measurement_times_s[{i}]" for i in range(times.size)]
    else:
        vals, where = [], []
        for lineno, line in enumerate(text.splitlines(), start=1):
            s = line.strip()
            if not s or s.startswith("#"):
                continue
            first = s.split(",")[0].strip()
            if first == "time_s" and not vals:
                continue
            try:
                vals.append(float(first))
            except ValueError:
                raise ValueError(f"{path}: line {lineno}: expected a time in seconds, got {first!r}") from None
            where.append(f"line {lineno}")
        times = np.asarray(vals, dtype=float)
    if times.size < 1:
        raise ValueError(f"{path}: no measurement times")
    for i in range(times.size):
        if not math.isfinite(times[i]):
            raise ValueError(f"{path}: {where[i]}: not a finite time")
        if i and times[i] <= times[i - 1]:
            raise ValueError(f"{path}: {where[i]}: {times[i]} s is not after {times[i - 1]} s (times must increase)")
        if scenario is not None and not (-1e-6 <= times[i] <= scenario.maneuver.duration_s + 1e-6):
            raise ValueError(
                f"{path}: {where[i]}: {times[i]} s lies outside the maneuver [0, {scenario.maneuver.duration_s}] s"
            )
    return times


def plot_truth(truth: TruthResult, path: str | Path) -> Path:
    """Radial distance over time with measurement markers (like seed 000, Fig. 5)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4))
    r_km = np.linalg.norm(truth.dense_states[:, :3], axis=1) / 1e3
    ax.plot(truth.dense_times_s / 3600.0, r_km, lw=0.8, color="C0", label="truth")
    ax.plot(
        truth.times_s / 3600.0,
        np.linalg.norm(truth.measured_positions_m, axis=1) / 1e3,
        "o",
        ms=3,
        color="C3",
        label=f"measurements ({truth.times_s.size}, sigma {truth.noise_sigma_m:.3g} m/axis)",
    )
    for (a, b), acc in zip(truth.segments_s, truth.accelerations_um_s2):
        if acc:
            ax.axvspan(a / 3600.0, b / 3600.0, color="C2", alpha=0.12, lw=0)
    ax.set_xlabel("time since epoch [h]")
    ax.set_ylabel("radial distance [km]")
    ax.set_title(f"{truth.scenario_name}: truth trajectory (thrust on: shaded)")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def write_truth_outputs(truth: TruthResult, out_dir: str | Path, *, figure: bool = True) -> dict[str, Path]:
    """Write ``measurements.csv``, ``measurements.oem``, ``truth.json`` (and ``truth.png``)."""
    from oed.measurements import write_measurements_csv, write_measurements_oem
    from oed.results import output_dir, write_json

    out = output_dir(out_dir)
    files = {
        "measurements_csv": write_measurements_csv(out / "measurements.csv", truth.times_s, truth.measured_positions_m),
        "measurements_oem": write_measurements_oem(
            out / "measurements.oem",
            truth.times_s,
            truth.measured_positions_m,
            truth.epoch,
            velocities_m_s=truth.states[:, 3:],
            object_name=truth.scenario_name,
        ),
    }
    files["truth_json"] = write_json(out / "truth.json", truth.to_json_dict())
    if figure:
        files["truth_png"] = plot_truth(truth, out / "truth.png")
    return files
