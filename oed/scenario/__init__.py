"""The scenario: one validated description of an orbit, a spacecraft, a maneuver, a
measurement plan and a prior, shared by every ``thrust-oed`` command.

A scenario is written once as TOML (see the README for the format) or picked by name from
the built-ins (``single-segment``, ``three-segment``, ``three-segment-a2``,
``seed000-example``) and loaded into the frozen :class:`Scenario` dataclass with
:func:`load_scenario`.  Every bad input raises :class:`ScenarioError` naming the key and what
was expected; nothing is clipped, guessed or dropped.

Units follow the key names: ``_km``, ``_m``, ``_s``, ``_min``, ``_h``, ``_deg``,
``_m_s`` (m/s), ``_um_s2`` (micrometre per second squared).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from oed.constants import GM_EARTH_M3_S2, R_EARTH_M

__all__ = [
    "ScenarioError",
    "Orbit",
    "Spacecraft",
    "Maneuver",
    "MeasurementPlan",
    "Prior",
    "Design",
    "InferenceSettings",
    "TruthSettings",
    "Scenario",
    "load_scenario",
    "scenario_from_dict",
    "builtin_scenarios",
    "BUILTIN_SCENARIOS",
]


class ScenarioError(ValueError):
    """A scenario input is missing, misspelt, of the wrong type or out of range."""


# --------------------------------------------------------------------------------------
# small validation helpers: each names the key it checks
# --------------------------------------------------------------------------------------


def _num(value: Any, key: str, *, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{key}: expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ScenarioError(f"{key}: expected a finite number, got {value!r}")
    if positive and v <= 0:
        raise ScenarioError(f"{key}: expected a positive number, got {value!r}")
    if nonneg and v < 0:
        raise ScenarioError(f"{key}: expected a non-negative number, got {value!r}")
    return v


def _int(value: Any, key: str, *, minimum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(f"{key}: expected an integer, got {value!r}")
    if minimum is not None and value < minimum:
        raise ScenarioError(f"{key}: expected an integer >= {minimum}, got {value!r}")
    return int(value)


def _interval_list(value: Any, key: str) -> tuple[tuple[float, float], ...]:
    if not isinstance(value, (list, tuple)):
        raise ScenarioError(f"{key}: expected a list of [start, end] pairs, got {value!r}")
    out = []
    for i, pair in enumerate(value):
        if not isinstance(pair, (list, tuple)) or len(pair) != 2:
            raise ScenarioError(f"{key}[{i}]: expected a [start, end] pair, got {pair!r}")
        a = _num(pair[0], f"{key}[{i}][0]")
        b = _num(pair[1], f"{key}[{i}][1]")
        if not b > a:
            raise ScenarioError(f"{key}[{i}]: end must be after start, got [{a}, {b}]")
        out.append((a, b))
    return tuple(out)


def _check_keys(table: dict, allowed: set[str], where: str) -> None:
    for key in table:
        if key not in allowed:
            close = difflib.get_close_matches(key, sorted(allowed), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise ScenarioError(
                f"unknown key '{where}{key}'{hint} (allowed in [{where.rstrip('.') or 'top level'}]: "
                f"{', '.join(sorted(allowed))})"
            )


def _table(data: dict, name: str, *, required: bool) -> dict:
    if name not in data:
        if required:
            raise ScenarioError(f"missing table [{name}]")
        return {}
    t = data[name]
    if not isinstance(t, dict):
        raise ScenarioError(f"[{name}]: expected a table, got {t!r}")
    return t


# --------------------------------------------------------------------------------------
# the dataclasses
# --------------------------------------------------------------------------------------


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
    def epoch_iso(self) -> str:
        return self.epoch.strftime("%Y-%m-%dT%H:%M:%S.%fZ")

    @property
    def reference_radius_m(self) -> float:
        """Radius r0 of the circular reference orbit used by the linear model (seed 001)."""
        return self.semi_major_axis_m

    @property
    def mean_motion_rad_s(self) -> float:
        return math.sqrt(GM_EARTH_M3_S2 / self.semi_major_axis_m**3)

    @property
    def period_s(self) -> float:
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
    mass_kg: float = 4.0
    drag_area_m2: float = 0.1
    cd: float = 1.0
    srp_area_m2: float = 0.1
    cr: float = 1.0


@dataclass(frozen=True)
class Maneuver:
    """Measurement period ``duration_h`` and thrust-on intervals ``segments_h``.

    One along-track acceleration parameter is estimated per segment; drag (constant
    along-track magnitude over the whole period) is estimated unless
    ``estimate_drag = false``.
    """

    duration_h: float
    segments_h: tuple[tuple[float, float], ...]
    true_acceleration_um_s2: tuple[float, ...] | None = None
    estimate_drag: bool = True

    @property
    def duration_s(self) -> float:
        return self.duration_h * 3600.0

    @property
    def segments_s(self) -> np.ndarray:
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


@dataclass(frozen=True)
class Design:
    """What the designer minimises and the mission constraints on the thrust plan.

    ``criterion``: ``"A"`` (trace), ``"D"`` (log det) or ``"variance"`` (one parameter) of
    the posterior covariance of ``parameters`` (default: all thrust segments).
    Segment-timing constraints apply when segments are optimised.
    """

    criterion: str = "A"
    parameters: tuple[str, ...] | None = None
    optimize: str = "measurements"
    min_segment_h: float = 0.5
    firing_budget_h: float | None = None
    min_coast_h: float | None = None
    grid_step_s: float = 60.0
    multistart: int = 2


@dataclass(frozen=True)
class InferenceSettings:
    """Settings of the full-dynamics inference (seed 000).  Defaults are seed 000's
    Section 6: Gaussian initial position about the first measurement (1-sigma
    ``position_sigma_m``), uniform initial velocity of width ``velocity_width_m_s`` about a
    two-point fit, uniform drag in ``drag_range_um_s2`` and thrust in ``thrust_range_um_s2``;
    Gaussian-process modelling error with seed 000 Table 3's kernels (scale in um/s^2,
    length in s, radial / along-track / cross-track)."""

    ensemble_size: int = 2500
    seed: int = 0
    gravity_degree: int = 30
    step_s: float = 60.0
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
    process_noise: bool = True
    # prior kinds per group, "gaussian" or "uniform" (seed 000 Section 6 defaults); a switch
    # keeps the group's mean and standard deviation (see inference.estimation.priors)
    position_prior: str = "gaussian"
    velocity_prior: str = "uniform"
    drag_prior: str = "uniform"
    thrust_prior: str = "uniform"
    # members propagated per batch by the ensemble inference (bounds memory)
    chunk_size: int = 250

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
    raw: dict = field(default_factory=dict, compare=False, repr=False)  # the validated TOML document

    # -- derived quantities used by every command --------------------------------------

    @property
    def design_parameters(self):
        """phi of seed 001 Eq. 1 for this scenario (:func:`oed.parameters.design_parameters`)."""
        from oed.parameters import design_parameters

        return design_parameters(self.maneuver.n_segments, self.maneuver.estimate_drag)

    @property
    def model_parameters(self):
        """psi of seed 000 Eq. 4 for this scenario (:func:`oed.parameters.model_parameters`;
        drag ``fixed`` when ``maneuver.estimate_drag`` is false)."""
        from oed.parameters import model_parameters

        return model_parameters(self.maneuver.n_segments, self.maneuver.estimate_drag)

    @property
    def thrust_parameter_names(self) -> list[str]:
        return self.model_parameters.thrust

    def uniform_times_s(self) -> np.ndarray:
        """The schedule the scenario asks for before optimisation.

        ``count``: ``linspace(0, T, count)`` with both ends (seed 001's "Constant" columns);
        ``interval_min``: ``0, dt, 2 dt, ... <= T`` (seed 000: 97 times over 16 h at 10 min);
        ``times_s``: as given.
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
        return int(self.uniform_times_s().size)

    def replace(self, **changes) -> "Scenario":
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d.pop("raw", None)
        d["orbit"]["epoch"] = self.orbit.epoch_iso
        return d


# --------------------------------------------------------------------------------------
# parsing
# --------------------------------------------------------------------------------------

_TOP_KEYS = {"name", "orbit", "spacecraft", "maneuver", "measurements", "prior", "design", "inference", "truth"}
_ORBIT_KEYS = {
    "epoch",
    "semi_major_axis_km",
    "eccentricity",
    "inclination_deg",
    "raan_deg",
    "arg_perigee_deg",
    "mean_anomaly_deg",
    "altitude_km",
    "arg_latitude_deg",
}


def _parse_epoch(value: Any) -> datetime:
    if isinstance(value, datetime):
        dt = value
    elif isinstance(value, str):
        text = value.strip()
        if text.endswith("Z"):
            text = text[:-1] + "+00:00"
        try:
            dt = datetime.fromisoformat(text)
        except ValueError:
            raise ScenarioError(
                f"orbit.epoch: expected an ISO 8601 UTC time such as '2022-01-01T00:00:00Z', got {value!r}"
            ) from None
    else:
        raise ScenarioError(f"orbit.epoch: expected an ISO 8601 UTC time string, got {value!r}")
    if dt.tzinfo is None:
        dt = dt.replace(tzinfo=timezone.utc)
    return dt.astimezone(timezone.utc)


def _parse_orbit(t: dict) -> Orbit:
    _check_keys(t, _ORBIT_KEYS, "orbit.")
    epoch = _parse_epoch(t.get("epoch", "2022-01-01T00:00:00Z"))
    if "inclination_deg" not in t:
        raise ScenarioError("orbit.inclination_deg: required")
    inc = _num(t["inclination_deg"], "orbit.inclination_deg")
    if not 0.0 <= inc <= 180.0:
        raise ScenarioError(f"orbit.inclination_deg: expected 0..180 deg, got {inc}")
    raan = _num(t.get("raan_deg", 0.0), "orbit.raan_deg")
    kepler = {"semi_major_axis_km", "eccentricity", "arg_perigee_deg", "mean_anomaly_deg"}
    if "altitude_km" in t:
        both = kepler & set(t)
        if both:
            raise ScenarioError(
                f"orbit: give either altitude_km (circular) or Keplerian elements, not both "
                f"(found altitude_km and {', '.join(sorted(both))})"
            )
        alt = _num(t["altitude_km"], "orbit.altitude_km", positive=True)
        a = R_EARTH_M + alt * 1e3
        return Orbit(epoch, a, 0.0, inc, raan, 0.0, _num(t.get("arg_latitude_deg", 0.0), "orbit.arg_latitude_deg"))
    if "arg_latitude_deg" in t:
        raise ScenarioError("orbit.arg_latitude_deg: only valid with altitude_km (circular orbit)")
    missing = sorted(k for k in kepler if k not in t)
    if missing:
        raise ScenarioError(
            f"orbit: missing {', '.join(missing)} (give altitude_km for a circular orbit, or all Keplerian elements)"
        )
    a = _num(t["semi_major_axis_km"], "orbit.semi_major_axis_km", positive=True) * 1e3
    if a <= R_EARTH_M:
        raise ScenarioError(f"orbit.semi_major_axis_km: {a / 1e3} km is inside the Earth (R = {R_EARTH_M / 1e3} km)")
    e = _num(t["eccentricity"], "orbit.eccentricity", nonneg=True)
    if e >= 1.0:
        raise ScenarioError(f"orbit.eccentricity: expected 0 <= e < 1, got {e}")
    if a * (1 - e) <= R_EARTH_M:
        raise ScenarioError(f"orbit: perigee radius {a * (1 - e) / 1e3:.1f} km is inside the Earth")
    return Orbit(
        epoch, a, e, inc, raan,
        _num(t["arg_perigee_deg"], "orbit.arg_perigee_deg"),
        _num(t["mean_anomaly_deg"], "orbit.mean_anomaly_deg"),
    )


def _parse_spacecraft(t: dict) -> Spacecraft:
    keys = {f.name for f in dataclasses.fields(Spacecraft)}
    _check_keys(t, keys, "spacecraft.")
    vals = {}
    for k in keys:
        if k in t:
            vals[k] = _num(t[k], f"spacecraft.{k}", positive=(k in ("mass_kg",)), nonneg=True)
    return Spacecraft(**vals)


def _parse_maneuver(t: dict) -> Maneuver:
    _check_keys(t, {"duration_h", "segments_h", "true_acceleration_um_s2", "estimate_drag"}, "maneuver.")
    if "duration_h" not in t:
        raise ScenarioError("maneuver.duration_h: required")
    T = _num(t["duration_h"], "maneuver.duration_h", positive=True)
    if "segments_h" not in t:
        raise ScenarioError("maneuver.segments_h: required (a list of [start, end] thrust-on intervals in hours)")
    segs = _interval_list(t["segments_h"], "maneuver.segments_h")
    if not segs:
        raise ScenarioError("maneuver.segments_h: at least one thrust segment is required")
    for i, (a, b) in enumerate(segs):
        if a < 0 or b > T:
            raise ScenarioError(
                f"maneuver.segments_h[{i}]: [{a}, {b}] h lies outside the measurement period [0, {T}] h"
            )
        if i and a < segs[i - 1][1]:
            raise ScenarioError(
                f"maneuver.segments_h[{i}]: [{a}, {b}] h overlaps or precedes segment {i - 1} "
                f"{list(segs[i - 1])} h (segments must be ordered and non-overlapping)"
            )
    estimate_drag = t.get("estimate_drag", True)
    if not isinstance(estimate_drag, bool):
        raise ScenarioError(f"maneuver.estimate_drag: expected true or false, got {estimate_drag!r}")
    if estimate_drag:
        thrust_time = sum(b - a for a, b in segs)
        if thrust_time >= T - 1e-12:
            raise ScenarioError(
                "maneuver.segments_h: the thruster is on for the whole period, so drag and thrust cannot be "
                "separated (seed 001, Section III); leave a thrust-free (coast) phase or set "
                "maneuver.estimate_drag = false"
            )
    true_acc = None
    if "true_acceleration_um_s2" in t:
        v = t["true_acceleration_um_s2"]
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            v = [v]
        if not isinstance(v, (list, tuple)) or len(v) != len(segs):
            raise ScenarioError(
                f"maneuver.true_acceleration_um_s2: expected one value per segment ({len(segs)}), got {v!r}"
            )
        true_acc = tuple(_num(x, f"maneuver.true_acceleration_um_s2[{i}]") for i, x in enumerate(v))
    return Maneuver(T, segs, true_acc, estimate_drag)


def _parse_measurements(t: dict, T_h: float) -> MeasurementPlan:
    _check_keys(t, {"count", "interval_min", "times_s", "min_spacing_min", "sigma_m", "blackout_h"}, "measurements.")
    given = [k for k in ("count", "interval_min", "times_s") if k in t]
    if len(given) != 1:
        raise ScenarioError(
            "measurements: give exactly one of count, interval_min or times_s"
            + (f" (found {', '.join(given)})" if given else "")
        )
    if "sigma_m" not in t:
        raise ScenarioError("measurements.sigma_m: required (1-sigma position noise per axis, m)")
    sigma = _num(t["sigma_m"], "measurements.sigma_m", positive=True)
    spacing = _num(t.get("min_spacing_min", 0.0), "measurements.min_spacing_min", nonneg=True)
    T = T_h * 3600.0
    blackout = _interval_list(t.get("blackout_h", []), "measurements.blackout_h")
    for i, (a, b) in enumerate(blackout):
        if a < 0 or b > T_h:
            raise ScenarioError(f"measurements.blackout_h[{i}]: [{a}, {b}] h lies outside [0, {T_h}] h")
    count = interval = times = None
    if "count" in t:
        count = _int(t["count"], "measurements.count", minimum=2)
        if (count - 1) * spacing * 60.0 > T * (1 + 1e-12):
            raise ScenarioError(
                f"measurements.count: {count} measurements at least {spacing} min apart need "
                f"{(count - 1) * spacing / 60.0:.3f} h, longer than maneuver.duration_h = {T_h} h"
            )
    elif "interval_min" in t:
        interval = _num(t["interval_min"], "measurements.interval_min", positive=True)
        if interval * 60.0 > T:
            raise ScenarioError(f"measurements.interval_min: {interval} min is longer than the period {T_h} h")
        if interval < spacing:
            raise ScenarioError(
                f"measurements.interval_min: {interval} min is below min_spacing_min = {spacing} min"
            )
    else:
        raw = t["times_s"]
        if not isinstance(raw, (list, tuple)) or len(raw) < 2:
            raise ScenarioError(f"measurements.times_s: expected a list of at least 2 times in seconds, got {raw!r}")
        times = tuple(_num(x, f"measurements.times_s[{i}]") for i, x in enumerate(raw))
        arr = np.asarray(times)
        bad = np.nonzero((arr < 0) | (arr > T))[0]
        if bad.size:
            raise ScenarioError(
                f"measurements.times_s[{bad[0]}]: {arr[bad[0]]} s lies outside the period [0, {T}] s"
            )
        gaps = np.diff(arr)
        low = np.nonzero(gaps < spacing * 60.0 - 1e-9)[0]
        if low.size:
            i = low[0]
            raise ScenarioError(
                f"measurements.times_s[{i + 1}]: {arr[i + 1]} s follows {arr[i]} s by {gaps[i]:.3f} s, "
                f"less than min_spacing_min = {spacing} min (times must be increasing)"
            )
    return MeasurementPlan(sigma, spacing, count, interval, times, blackout)


def _parse_prior(t: dict) -> Prior:
    keys = {f.name for f in dataclasses.fields(Prior)}
    _check_keys(t, keys, "prior.")
    return Prior(**{k: _num(t[k], f"prior.{k}", positive=True) for k in keys if k in t})


def _parse_simple(t: dict, cls, where: str):
    """Parse a table into a dataclass whose fields are numbers, ints, bools, strings or
    tuples of those, checking each value against the field's default type."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    _check_keys(t, set(fields), f"{where}.")
    defaults = cls()
    vals = {}
    for k, v in t.items():
        d = getattr(defaults, k)
        key = f"{where}.{k}"
        if isinstance(d, bool):
            if not isinstance(v, bool):
                raise ScenarioError(f"{key}: expected true or false, got {v!r}")
            vals[k] = v
        elif isinstance(d, int):
            vals[k] = _int(v, key, minimum=0)
        elif isinstance(d, float):
            vals[k] = _num(v, key, positive=True)
        elif isinstance(d, str):
            if not isinstance(v, str):
                raise ScenarioError(f"{key}: expected a string, got {v!r}")
            vals[k] = v
        elif isinstance(d, tuple):
            if not isinstance(v, (list, tuple)):
                raise ScenarioError(f"{key}: expected a list, got {v!r}")
            if d and isinstance(d[0], str):
                if not all(isinstance(x, str) for x in v):
                    raise ScenarioError(f"{key}: expected a list of strings, got {v!r}")
                vals[k] = tuple(v)
            else:
                if len(v) != len(d):
                    raise ScenarioError(f"{key}: expected {len(d)} numbers, got {v!r}")
                vals[k] = tuple(_num(x, f"{key}[{i}]") for i, x in enumerate(v))
        elif d is None:
            if k in ("parameters", "third_body"):
                if not isinstance(v, (list, tuple)) or not all(isinstance(x, str) for x in v):
                    raise ScenarioError(f"{key}: expected a list of names, got {v!r}")
                vals[k] = tuple(v)
            else:
                vals[k] = _num(v, key, positive=True)
        else:  # pragma: no cover - programming error
            raise TypeError(f"unsupported field {key}")
    return cls(**vals)


def _parse_gp_bands(v) -> tuple:
    """``[[inference.gp_bands]]``: frequency_cpr >= 0, length_s > 0, scale_um_s2 (3 values >= 0)."""
    if not isinstance(v, (list, tuple)):
        raise ScenarioError(f"inference.gp_bands: expected an array of tables ([[inference.gp_bands]]), got {v!r}")
    out = []
    for i, b in enumerate(v):
        key = f"inference.gp_bands[{i}]"
        if not isinstance(b, dict):
            raise ScenarioError(f"{key}: expected a table with frequency_cpr, length_s, scale_um_s2, got {b!r}")
        _check_keys(b, {"frequency_cpr", "length_s", "scale_um_s2"}, f"{key}.")
        for k in ("frequency_cpr", "length_s", "scale_um_s2"):
            if k not in b:
                raise ScenarioError(f"{key}: missing {k}")
        f = _num(b["frequency_cpr"], f"{key}.frequency_cpr", nonneg=True)
        L = _num(b["length_s"], f"{key}.length_s", positive=True)
        sc = b["scale_um_s2"]
        if not isinstance(sc, (list, tuple)) or len(sc) != 3:
            raise ScenarioError(f"{key}.scale_um_s2: expected 3 numbers (radial, along-track, cross-track), got {sc!r}")
        scales = tuple(_num(x, f"{key}.scale_um_s2[{j}]", nonneg=True) for j, x in enumerate(sc))
        out.append((float(f), float(L), scales))
    return tuple(out)


def _parse_design(t: dict, scenario_params: list[str]) -> Design:
    d = _parse_simple(t, Design, "design")
    if d.criterion not in CRITERIA:
        raise ScenarioError(f"design.criterion: expected one of {', '.join(CRITERIA)}, got {d.criterion!r}")
    if d.optimize not in OPTIMIZE:
        raise ScenarioError(f"design.optimize: expected one of {', '.join(OPTIMIZE)}, got {d.optimize!r}")
    if d.parameters is not None:
        for p in d.parameters:
            if p not in scenario_params:
                raise ScenarioError(
                    f"design.parameters: unknown parameter {p!r} (this scenario has {', '.join(scenario_params)})"
                )
        if d.criterion == "variance" and len(d.parameters) != 1:
            raise ScenarioError("design.parameters: the 'variance' criterion takes exactly one parameter")
    elif d.criterion == "variance":
        raise ScenarioError("design.parameters: the 'variance' criterion needs one parameter, e.g. ['a2']")
    return d


def scenario_from_dict(data: dict, source: str = "<dict>") -> Scenario:
    """Validate a parsed TOML document and build the :class:`Scenario`."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: expected a TOML table at top level")
    _check_keys(data, _TOP_KEYS, "")
    name = data.get("name", Path(source).stem if source != "<dict>" else "scenario")
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"name: expected a non-empty string, got {name!r}")
    orbit = _parse_orbit(_table(data, "orbit", required=True))
    spacecraft = _parse_spacecraft(_table(data, "spacecraft", required=False))
    maneuver = _parse_maneuver(_table(data, "maneuver", required=True))
    measurements = _parse_measurements(_table(data, "measurements", required=True), maneuver.duration_h)
    prior = _parse_prior(_table(data, "prior", required=False))
    from oed.parameters import design_parameters

    params = design_parameters(maneuver.n_segments, maneuver.estimate_drag).names
    design = _parse_design(_table(data, "design", required=False), params)
    inf_table = dict(_table(data, "inference", required=False))
    bands = _parse_gp_bands(inf_table.pop("gp_bands", []))
    inference = dataclasses.replace(_parse_simple(inf_table, InferenceSettings, "inference"), gp_bands=bands)
    if len(inference.gp_kernel) != 3 or any(k not in ("eq", "deq") for k in inference.gp_kernel):
        raise ScenarioError(f"inference.gp_kernel: expected three of 'eq', 'deq' (radial, along-track, "
                            f"cross-track), got {list(inference.gp_kernel)}")
    truth = _parse_simple(_table(data, "truth", required=False), TruthSettings, "truth")
    for body in truth.third_body:
        if body not in ("sun", "moon"):
            raise ScenarioError(f"truth.third_body: expected 'sun' and/or 'moon', got {body!r}")
    import copy

    return Scenario(name, orbit, spacecraft, maneuver, measurements, prior, design, inference, truth, source,
                    copy.deepcopy(data))


def load_scenario(spec: "str | Path | Scenario") -> Scenario:
    """Load a scenario from a TOML file path or a built-in name (see :data:`BUILTIN_SCENARIOS`)."""
    if isinstance(spec, Scenario):
        return spec
    text_spec = str(spec)
    if text_spec in BUILTIN_SCENARIOS:
        return scenario_from_dict(tomllib.loads(BUILTIN_SCENARIOS[text_spec]), source=f"builtin:{text_spec}")
    path = Path(text_spec)
    if not path.exists():
        raise ScenarioError(
            f"scenario {text_spec!r}: no such file and not a built-in scenario "
            f"(built-ins: {', '.join(BUILTIN_SCENARIOS)})"
        )
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"scenario {text_spec!r}: not readable as TOML: {exc}") from None
    return scenario_from_dict(data, source=str(path))


def builtin_scenarios() -> list[str]:
    return list(BUILTIN_SCENARIOS)


# --------------------------------------------------------------------------------------
# built-in scenarios
# --------------------------------------------------------------------------------------

_SEED001_COMMON = """
[spacecraft]
mass_kg = 4.0
drag_area_m2 = 0.1
cd = 1.0
srp_area_m2 = 0.1
cr = 1.0

[measurements]
count = 50
min_spacing_min = 5.0
sigma_m = 33.333333333333336      # sigma_p = 100/3 m (seed 001, Eq. 9)

[prior]                               # seed 001, Eq. 8
position_sigma_m = 33.333333333333336
velocity_sigma_m_s = 0.33333333333333333
acceleration_sigma_um_s2 = 8.333333333333334
"""

BUILTIN_SCENARIOS: dict[str, str] = {
    "single-segment": """
name = "single-segment"               # seed 001, Section IV.A / Table 1
[orbit]
epoch = "2022-01-01T00:00:00Z"
altitude_km = 425.0
inclination_deg = 52.0

[maneuver]
duration_h = 10.0
segments_h = [[0.0, 5.0]]
true_acceleration_um_s2 = [25.0]
"""
    + _SEED001_COMMON,
    "three-segment": """
name = "three-segment"                # seed 001, Section IV.B / Table 2 (5 min spacing: see README)
[orbit]
epoch = "2022-01-01T00:00:00Z"
altitude_km = 425.0
inclination_deg = 90.0

[maneuver]
duration_h = 16.0
segments_h = [[0.0, 4.0], [4.0, 8.0], [8.0, 12.0]]
true_acceleration_um_s2 = [25.0, 25.0, 25.0]
"""
    + _SEED001_COMMON,
    "three-segment-a2": """
name = "three-segment-a2"             # seed 001, Section IV.C / Table 3 (5 min spacing: see README)
[orbit]
epoch = "2022-01-01T00:00:00Z"
altitude_km = 425.0
inclination_deg = 90.0

[maneuver]
duration_h = 16.0
segments_h = [[0.0, 4.0], [4.0, 8.0], [8.0, 12.0]]
true_acceleration_um_s2 = [25.0, 25.0, 25.0]

[design]
criterion = "variance"
parameters = ["a2"]
"""
    + _SEED001_COMMON,
    "seed000-example": """
name = "seed000-example"              # seed 000, Table 2 and Section 7
[orbit]
epoch = "2022-01-01T00:00:00Z"
semi_major_axis_km = 6789.0488
eccentricity = 0.0003393
inclination_deg = 51.6441
raan_deg = 76.2242
arg_perigee_deg = 119.8379
mean_anomaly_deg = 30.2224

[spacecraft]
mass_kg = 4.0
drag_area_m2 = 0.1
cd = 1.0
srp_area_m2 = 0.1
cr = 1.0

[maneuver]
duration_h = 16.0
segments_h = [[0.0, 8.0]]
true_acceleration_um_s2 = [25.0]

[measurements]
interval_min = 10.0                   # 97 measurements over 16 h
min_spacing_min = 5.0
sigma_m = 3.3333333333333335          # 3-sigma 10 m GPS noise per axis

[prior]                               # moments of seed 000's Section 6 priors
position_sigma_m = 3.3333333333333335 # Gaussian, 3-sigma 10 m
velocity_sigma_m_s = 0.5773502691896258   # uniform, 2 m/s wide
drag_sigma_um_s2 = 2.0207259421636903     # uniform [0, 7]
acceleration_sigma_um_s2 = 11.547005383792516  # uniform [0, 40]
""",
}
