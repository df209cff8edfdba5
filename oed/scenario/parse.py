"""Scenario parsing: a TOML document (as a dict) -> the validated :class:`Scenario`.

Every bad input raises :class:`ScenarioError` naming the key (``orbit.eccentricity``,
``measurements.times_s[3]``) and what was expected; a misspelt key is answered with the
nearest valid one ("did you mean 'eccentricity'?").  Nothing is clipped, guessed or
dropped.  Measurement times given as ``measurements.times_s`` go through the one time
validator :func:`oed.measurements.check_times`.
"""

from __future__ import annotations

import copy
import dataclasses
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from oed.constants import R_EARTH_M
from oed.measurements import check_times
from oed.parameters import design_parameters
from oed.scenario.keys import table_keys
from oed.scenario.maneuver import check_firings, parse_maneuver
from oed.scenario.model import (
    CRITERIA,
    DEFAULT_KERNEL,
    DESIGN_MODELS,
    GP_KEYS,
    KERNEL_MODES,
    OPTIMIZE,
    OUTLIER_ACTIONS,
    Design,
    InferenceSettings,
    MeasurementPlan,
    Orbit,
    Prior,
    Scenario,
    ScenarioError,
    Spacecraft,
    TruthSettings,
)
from oed.scenario.values import (
    check_keys,
    get_table,
    integer,
    interval_list,
    number,
    resolve_file,
)

__all__ = ["scenario_from_dict"]


_TOP_KEYS = table_keys("")
_ORBIT_KEYS = table_keys("orbit")


MIN_PERIGEE_ALTITUDE_KM = 100.0
"""Lowest perigee altitude accepted: below ~100 km the atmosphere ends an orbit within hours."""
MAX_APOGEE_ALTITUDE_KM = 50000.0
"""Highest apogee altitude accepted: beyond geostationary (35786 km) with room, where GPS
fixes still exist; a larger number is usually metres given as kilometres."""
SPACECRAFT_RANGES = {"mass_kg": (0.0, 1e6), "drag_area_m2": (0.0, 1e3), "cd": (0.0, 10.0), "srp_area_m2": (0.0, 1e3),
                     "cr": (0.0, 2.0)}
"""Physical ranges of the ``[spacecraft]`` keys (mass above 0; Cr = 1 + reflectivity <= 2)."""


def _check_altitudes(key: str, perigee_km: float, apogee_km: float, given_km: float, low_km: float) -> None:
    """Perigee and apogee altitudes inside [MIN_PERIGEE_ALTITUDE_KM, MAX_APOGEE_ALTITUDE_KM];
    ``given_km`` is the number the user wrote, which names metres when it is 1000x too large
    (``given_km / 1000 >= low_km`` would be valid)."""
    if apogee_km > MAX_APOGEE_ALTITUDE_KM:
        hint = (f" (metres given as km? {given_km:g} m = {given_km / 1e3:g} km)" if given_km / 1e3 >= low_km else "")
        raise ScenarioError(f"{key}: an apogee altitude of {apogee_km:g} km is beyond {MAX_APOGEE_ALTITUDE_KM:g} km "
                            f"(geostationary orbit is at 35786 km){hint}")
    if perigee_km < MIN_PERIGEE_ALTITUDE_KM:
        raise ScenarioError(f"{key}: a perigee altitude of {perigee_km:g} km is below {MIN_PERIGEE_ALTITUDE_KM:g} km, "
                            "where the atmosphere ends an orbit within hours")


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
    check_keys(t, _ORBIT_KEYS, "orbit.")
    epoch = _parse_epoch(t.get("epoch", "2022-01-01T00:00:00Z"))
    if "inclination_deg" not in t:
        raise ScenarioError("orbit.inclination_deg: required")
    inc = number(t["inclination_deg"], "orbit.inclination_deg")
    if not 0.0 <= inc <= 180.0:
        raise ScenarioError(f"orbit.inclination_deg: expected 0..180 deg, got {inc}")
    raan = number(t.get("raan_deg", 0.0), "orbit.raan_deg")
    kepler = {"semi_major_axis_km", "eccentricity", "arg_perigee_deg", "mean_anomaly_deg"}
    if "altitude_km" in t:
        both = kepler & set(t)
        if both:
            raise ScenarioError(
                f"orbit: give either altitude_km (circular) or Keplerian elements, not both "
                f"(found altitude_km and {', '.join(sorted(both))})"
            )
        alt = number(t["altitude_km"], "orbit.altitude_km", positive=True)
        _check_altitudes("orbit.altitude_km", alt, alt, alt, MIN_PERIGEE_ALTITUDE_KM)
        a = R_EARTH_M + alt * 1e3
        return Orbit(epoch, a, 0.0, inc, raan, 0.0, number(t.get("arg_latitude_deg", 0.0), "orbit.arg_latitude_deg"))
    if "arg_latitude_deg" in t:
        raise ScenarioError("orbit.arg_latitude_deg: only valid with altitude_km (circular orbit)")
    missing = sorted(k for k in kepler if k not in t)
    if missing:
        raise ScenarioError(
            f"orbit: missing {', '.join(missing)} (give altitude_km for a circular orbit, or all Keplerian elements)"
        )
    a = number(t["semi_major_axis_km"], "orbit.semi_major_axis_km", positive=True) * 1e3
    if a <= R_EARTH_M:
        raise ScenarioError(f"orbit.semi_major_axis_km: {a / 1e3} km is inside the Earth (R = {R_EARTH_M / 1e3} km)")
    e = number(t["eccentricity"], "orbit.eccentricity", nonneg=True)
    if e >= 1.0:
        raise ScenarioError(f"orbit.eccentricity: expected 0 <= e < 1, got {e}")
    if a * (1 - e) <= R_EARTH_M:
        raise ScenarioError(f"orbit: perigee radius {a * (1 - e) / 1e3:.1f} km is inside the Earth")
    _check_altitudes("orbit.semi_major_axis_km / eccentricity", (a * (1 - e) - R_EARTH_M) / 1e3,
                     (a * (1 + e) - R_EARTH_M) / 1e3, a / 1e3, R_EARTH_M / 1e3 + MIN_PERIGEE_ALTITUDE_KM)
    return Orbit(
        epoch, a, e, inc, raan,
        number(t["arg_perigee_deg"], "orbit.arg_perigee_deg"),
        number(t["mean_anomaly_deg"], "orbit.mean_anomaly_deg"),
    )


def _parse_spacecraft(t: dict) -> Spacecraft:
    keys = {f.name for f in dataclasses.fields(Spacecraft)}
    check_keys(t, keys, "spacecraft.")
    vals = {}
    for k in keys:
        if k in t:
            vals[k] = number(t[k], f"spacecraft.{k}", positive=(k == "mass_kg"), nonneg=True)
    for k, (lo, hi) in SPACECRAFT_RANGES.items():
        if k in vals and not lo <= vals[k] <= hi:
            raise ScenarioError(f"spacecraft.{k}: expected a value in [{lo:g}, {hi:g}], got {vals[k]:g}")
    sc = Spacecraft(**vals)
    if not sc.mass_sigma_kg < sc.mass_kg:
        raise ScenarioError(f"spacecraft.mass_sigma_kg: expected a 1-sigma below the mass ({sc.mass_kg:g} kg), "
                            f"got {sc.mass_sigma_kg:g} kg")
    return sc


def _parse_measurements(t: dict, T_h: float) -> MeasurementPlan:
    check_keys(t, table_keys("measurements"), "measurements.")
    given = [k for k in ("count", "interval_min", "times_s") if k in t]
    if len(given) != 1:
        raise ScenarioError(
            "measurements: give exactly one of count, interval_min or times_s"
            + (f" (found {', '.join(given)})" if given else "")
        )
    if "sigma_m" not in t:
        raise ScenarioError("measurements.sigma_m: required (1-sigma position noise per axis, m)")
    sigma = number(t["sigma_m"], "measurements.sigma_m", positive=True)
    spacing = number(t.get("min_spacing_min", 0.0), "measurements.min_spacing_min", nonneg=True)
    T = T_h * 3600.0
    blackout = interval_list(t.get("blackout_h", []), "measurements.blackout_h")
    for i, (a, b) in enumerate(blackout):
        if a < 0 or b > T_h:
            raise ScenarioError(f"measurements.blackout_h[{i}]: [{a}, {b}] h lies outside [0, {T_h}] h")
    count = interval = times = None
    if "count" in t:
        count = integer(t["count"], "measurements.count", minimum=2)
        if (count - 1) * spacing * 60.0 > T * (1 + 1e-12):
            raise ScenarioError(
                f"measurements.count: {count} measurements at least {spacing} min apart need "
                f"{(count - 1) * spacing / 60.0:.3f} h, longer than maneuver.duration_h = {T_h} h"
            )
    elif "interval_min" in t:
        interval = number(t["interval_min"], "measurements.interval_min", positive=True)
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
        times = tuple(number(x, f"measurements.times_s[{i}]") for i, x in enumerate(raw))
        arr = check_times(times, "measurements.times_s", min_count=2, duration_s=T, error=ScenarioError)
        gaps = np.diff(arr)
        low = np.nonzero(gaps < spacing * 60.0 - 1e-9)[0]
        if low.size:
            i = int(low[0])
            raise ScenarioError(
                f"measurements.times_s[{i + 1}]: {arr[i + 1]:g} s follows {arr[i]:g} s by {gaps[i]:g} s, "
                f"less than min_spacing_min = {spacing:g} min"
            )
    return MeasurementPlan(sigma, spacing, count, interval, times, blackout)


def _parse_prior(t: dict) -> Prior:
    keys = {f.name for f in dataclasses.fields(Prior)}
    check_keys(t, keys, "prior.")
    return Prior(**{k: number(t[k], f"prior.{k}", positive=True) for k in keys if k in t})


def _parse_simple(t: dict, cls, where: str):
    """Parse a table into a dataclass whose fields are numbers, ints, bools, strings or
    tuples of those, checking each value against the field's default type."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    check_keys(t, set(fields), f"{where}.")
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
            vals[k] = integer(v, key, minimum=0)
        elif isinstance(d, float):
            vals[k] = number(v, key, positive=True)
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
                vals[k] = tuple(number(x, f"{key}[{i}]") for i, x in enumerate(v))
        elif d is None:
            if k in ("parameters", "third_body"):
                if not isinstance(v, (list, tuple)) or not all(isinstance(x, str) for x in v):
                    raise ScenarioError(f"{key}: expected a list of names, got {v!r}")
                vals[k] = tuple(v)
            else:
                vals[k] = number(v, key, positive=True)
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
        check_keys(b, table_keys("inference.gp_bands"), f"{key}.")
        for k in ("frequency_cpr", "length_s", "scale_um_s2"):
            if k not in b:
                raise ScenarioError(f"{key}: missing {k}")
        f = number(b["frequency_cpr"], f"{key}.frequency_cpr", nonneg=True)
        L = number(b["length_s"], f"{key}.length_s", positive=True)
        sc = b["scale_um_s2"]
        if not isinstance(sc, (list, tuple)) or len(sc) != 3:
            raise ScenarioError(f"{key}.scale_um_s2: expected 3 numbers (radial, along-track, cross-track), got {sc!r}")
        scales = tuple(number(x, f"{key}.scale_um_s2[{j}]", nonneg=True) for j, x in enumerate(sc))
        out.append((float(f), float(L), scales))
    return tuple(out)


def _parse_design(t: dict, scenario_params: list[str]) -> Design:
    d = _parse_simple(t, Design, "design")
    if d.criterion not in CRITERIA:
        raise ScenarioError(f"design.criterion: expected one of {', '.join(CRITERIA)}, got {d.criterion!r}")
    if d.optimize not in OPTIMIZE:
        raise ScenarioError(f"design.optimize: expected one of {', '.join(OPTIMIZE)}, got {d.optimize!r}")
    if d.model not in DESIGN_MODELS or not 0 < d.max_off_axis_deg <= 90:
        raise ScenarioError(f"design.model / max_off_axis_deg: expected one of {', '.join(DESIGN_MODELS)} and an "
                            f"angle in (0, 90] deg, got {d.model!r} and {d.max_off_axis_deg!r}")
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
    """Validate a parsed TOML document and build the :class:`Scenario`.

    Args:
        data: the document (``tomllib.loads`` output, or an equivalent dict).
        source: where it came from, for messages and ``Scenario.source``; a file's stem
            names a scenario without a ``name`` key.

    Returns:
        The frozen :class:`Scenario` (``raw`` holds a deep copy of ``data``).

    Raises:
        ScenarioError: naming the key and what was expected.
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: expected a TOML table at top level")
    check_keys(data, _TOP_KEYS, "")
    name = data.get("name", Path(source).stem if source != "<dict>" else "scenario")
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"name: expected a non-empty string, got {name!r}")
    orbit = _parse_orbit(get_table(data, "orbit", required=True))
    spacecraft = _parse_spacecraft(get_table(data, "spacecraft", required=False))
    maneuver = parse_maneuver(get_table(data, "maneuver", required=True), orbit)
    measurements = _parse_measurements(get_table(data, "measurements", required=True), maneuver.duration_h)
    prior = _parse_prior(get_table(data, "prior", required=False))
    params = design_parameters(maneuver.n_segments, maneuver.estimate_drag).names
    design = _parse_design(get_table(data, "design", required=False), params)
    inf_table = dict(get_table(data, "inference", required=False))
    bands = _parse_gp_bands(inf_table.pop("gp_bands", []))
    inference = dataclasses.replace(_parse_simple(inf_table, InferenceSettings, "inference"), gp_bands=bands)
    if "kernel" not in inf_table and not any(k in inf_table for k in GP_KEYS) and not bands:  # no kernel given
        inference = dataclasses.replace(inference, kernel=DEFAULT_KERNEL)
    if inference.drag_density not in ("constant", "exponential", "nrlmsise"):
        raise ScenarioError(f"inference.drag_density: expected 'constant' (seed 000 Eq. 9), 'exponential' or "
                            f"'nrlmsise', got "
                            f"{inference.drag_density!r}")
    if len(inference.gp_kernel) != 3 or any(k not in ("eq", "deq") for k in inference.gp_kernel):
        raise ScenarioError(f"inference.gp_kernel: expected three of 'eq', 'deq' (radial, along-track, "
                            f"cross-track), got {list(inference.gp_kernel)}")
    if inference.outliers not in OUTLIER_ACTIONS:
        raise ScenarioError(f"inference.outliers: expected one of {', '.join(OUTLIER_ACTIONS)}, "
                            f"got {inference.outliers!r}")
    if inference.kernel not in KERNEL_MODES:
        raise ScenarioError(f"inference.kernel: expected one of {', '.join(KERNEL_MODES)}, got {inference.kernel!r}")
    given = [k for k in GP_KEYS if k in inf_table or (k == "gp_bands" and bands)]
    if inference.kernel in ("auto", "empirical") and given:
        raise ScenarioError(f"inference.kernel = '{inference.kernel}' calibrates the modelling-error kernel on the "
                            f"scenario's orbit; remove {', '.join(given)} or set kernel = 'explicit'")
    if inference.error_series:
        inference = dataclasses.replace(inference, error_series=resolve_file(inference.error_series, source))
    check_firings(maneuver, inference, "campaign" in data["maneuver"], measurements, T_s=maneuver.duration_s)
    truth = _parse_simple(get_table(data, "truth", required=False), TruthSettings, "truth")
    for body in truth.third_body:
        if body not in ("sun", "moon"):
            raise ScenarioError(f"truth.third_body: expected 'sun' and/or 'moon', got {body!r}")
    return Scenario(name, orbit, spacecraft, maneuver, measurements, prior, design, inference, truth, source,
                    copy.deepcopy(data))

