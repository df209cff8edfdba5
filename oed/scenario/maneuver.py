"""The ``[maneuver]`` table: the thrust-on segments listed one by one (``segments_h``) or, for a
firing campaign, the compact ``[maneuver.campaign]`` form of many firings, expanded into the
segments every layer uses.

A duty-cycled electric thruster fires for hours at a time over days to weeks, limited by
power and eclipse.  Instead of listing every firing, a scenario gives the pattern:

* **by period**: ``first_start_h``, ``period_h`` (start to start) and ``length_h`` (or
  ``duty_cycle``, the fraction of the period on), ``count`` firings;
* **by orbit**: ``every_orbits = N``: a firing every N revolutions, each starting when the
  osculating argument of latitude reaches ``arg_latitude_deg`` on the two-body + J2 orbit
  from the scenario's elements (:func:`oed.j2_orbit.arg_latitude_times_s`; a mean-element
  rate from the osculating semi-major axis drifts by ~0.2 deg per revolution in LEO), the
  first one at or after ``first_start_h``; ``length_h`` or ``duty_cycle`` (of the mean
  interval of N revolutions).
* **sunlit** (a solar-electric thruster): ``every_orbits = N`` with ``sunlit = true``: a firing
  every N sunlit passes, each starting when the spacecraft leaves the Earth's shadow
  (:func:`oed.sunlight.sunlit_passes`: the same J2 orbit, brahe's Sun and conical shadow) and
  lasting ``length_h``, or the whole pass up to the next shadow entry when ``length_h`` is
  left out.  A ``length_h`` longer than a pass is refused, naming the shortest pass.

Without ``count``, every firing that ends by ``maneuver.duration_h`` is planned.  The times
are rounded to the second.  Every inconsistency (a firing at least as long as its period,
one that runs past the arc, no firing at all) is a :class:`~oed.scenario.model.ScenarioError`
naming the key.

Example:
    >>> segs = expand_campaign({"first_start_h": 1.0, "period_h": 12.0, "length_h": 3.0, "count": 8},
    ...                        duration_h=96.0)
    >>> segs[0], segs[-1], len(segs)
    ((1.0, 4.0), (85.0, 88.0), 8)
"""

from __future__ import annotations

import math

import numpy as np

from oed.j2_orbit import arg_latitude_times_s
from oed.scenario.keys import table_keys
from oed.scenario.model import InferenceSettings, Maneuver, MeasurementPlan, Orbit, ScenarioError
from oed.scenario.values import check_keys, integer, interval_list, number, number_list

__all__ = ["CAMPAIGN_KEYS", "THRUST_MODELS", "expand_campaign", "parse_maneuver", "check_firings"]

CAMPAIGN_KEYS = table_keys("maneuver.campaign")
"""The keys of ``[maneuver.campaign]`` (:data:`oed.scenario.keys.KEYS`)."""

_W = "maneuver.campaign."


def _length_h(t: dict, period_h: float, what: str) -> float:
    given = [k for k in ("length_h", "duty_cycle") if k in t]
    if len(given) != 1:
        raise ScenarioError(f"{_W[:-1]}: give exactly one of length_h or duty_cycle"
                            + (f" (found {', '.join(given)})" if given else ""))
    if "duty_cycle" in t:
        dc = number(t["duty_cycle"], _W + "duty_cycle", positive=True)
        if dc >= 1.0:
            raise ScenarioError(f"{_W}duty_cycle: expected a fraction in (0, 1) of {what} ({period_h:g} h), got "
                                f"{dc:g}: the firings would overlap themselves")
        return dc * period_h
    length = number(t["length_h"], _W + "length_h", positive=True)
    if length >= period_h:
        raise ScenarioError(f"{_W}length_h: {length:g} h firings every {period_h:g} h ({what}) overlap themselves; "
                            "expected a length shorter than the period")
    return length


def expand_campaign(table: dict, duration_h: float, orbit: Orbit | None = None) -> tuple[tuple[float, float], ...]:
    """The thrust-on segments ``((start_h, end_h), ...)`` of a ``[maneuver.campaign]`` table.

    Args:
        table: the table (keys :data:`CAMPAIGN_KEYS`).
        duration_h: the arc, ``maneuver.duration_h``.
        orbit: the initial orbit (needed by ``every_orbits``).

    Returns:
        Ordered, non-overlapping segments in hours, inside ``[0, duration_h]``.

    Raises:
        ScenarioError: naming the key (see the module docstring).
    """
    if not isinstance(table, dict):
        raise ScenarioError(f"{_W[:-1]}: expected a table, got {table!r}")
    check_keys(table, CAMPAIGN_KEYS, _W)
    first = number(table.get("first_start_h", 0.0), _W + "first_start_h", nonneg=True)
    by = [k for k in ("period_h", "every_orbits") if k in table]
    if len(by) != 1:
        raise ScenarioError(f"{_W[:-1]}: give exactly one of period_h (start to start) or every_orbits"
                            + (f" (found {', '.join(by)})" if by else ""))
    sunlit = table.get("sunlit", False)
    if not isinstance(sunlit, bool):
        raise ScenarioError(f"{_W}sunlit: expected true or false, got {sunlit!r}")
    if "period_h" in table:
        for key in ("arg_latitude_deg", "sunlit"):
            if key in table:
                raise ScenarioError(f"{_W}{key}: applies to every_orbits, not to period_h")
        period_h = number(table["period_h"], _W + "period_h", positive=True)
        start_h, what = first, "the period"
    else:
        if orbit is None:
            raise ScenarioError(f"{_W}every_orbits: needs the scenario's orbit")
        every = integer(table["every_orbits"], _W + "every_orbits", minimum=1)
        if sunlit:
            return _sunlit_campaign(table, duration_h, orbit, first, every)
        u_target = number(table.get("arg_latitude_deg", 0.0), _W + "arg_latitude_deg")
        from oed.frames import initial_state_eci  # CasADi: not at import (the CLI's parser)

        crossings = arg_latitude_times_s(initial_state_eci(orbit), u_target, duration_h * 3600.0) / 3600.0
        crossings = crossings[crossings >= first - 1e-9][::every]
        if crossings.size < 2:
            raise ScenarioError(f"{_W}every_orbits: {every} revolution(s) from first_start_h = {first:g} h leave fewer "
                                f"than two firings in maneuver.duration_h = {duration_h:g} h; use period_h")
        period_h = float(np.mean(np.diff(crossings)))
        start_h, what = float(crossings[0]), f"{every} revolution(s)"
    length = _length_h(table, period_h, what)
    if "count" in table:
        count = integer(table["count"], _W + "count", minimum=1)
    else:
        count = (max(0, math.floor((duration_h - length - start_h) / period_h + 1e-9) + 1) if "period_h" in table
                 else int(np.sum(crossings + length <= duration_h + 1e-9)))
        if count == 0:
            raise ScenarioError(f"{_W[:-1]}: no {length:g} h firing starting at {start_h:.4g} h fits in "
                                f"maneuver.duration_h = {duration_h:g} h")
    starts = start_h + period_h * np.arange(count) if "period_h" in table else crossings[:count]
    if "every_orbits" in table and count > crossings.size:
        raise ScenarioError(f"{_W}count: {count} firings every {every} revolution(s) from {start_h:.4g} h need more "
                            f"than maneuver.duration_h = {duration_h:g} h ({crossings.size} fit)")
    segs = tuple((round(a * 3600.0) / 3600.0, round((a + length) * 3600.0) / 3600.0) for a in starts)
    if segs[-1][1] > duration_h + 1e-9:
        raise ScenarioError(f"{_W}count: {count} firings of {length:g} h every {period_h:.4g} h from "
                            f"{start_h:.4g} h end at {segs[-1][1]:.4g} h, past maneuver.duration_h = {duration_h:g} h")
    return segs


def _sunlit_campaign(table: dict, duration_h: float, orbit: Orbit, first: float, every: int):
    """``every_orbits`` with ``sunlit = true``: the firings of every N-th sunlit pass."""
    if "arg_latitude_deg" in table or "duty_cycle" in table:
        key = "arg_latitude_deg" if "arg_latitude_deg" in table else "duty_cycle"
        raise ScenarioError(f"{_W}{key}: a sunlit campaign starts each firing at the shadow exit and lasts length_h "
                            f"(or the whole pass); leave out {key}")
    from oed.frames import initial_state_eci
    from oed.sunlight import sunlit_passes

    a, b = sunlit_passes(initial_state_eci(orbit), orbit.epoch, duration_h * 3600.0)
    a, b = a / 3600.0, b / 3600.0
    keep = a >= first - 1e-9
    a, b = a[keep][::every], b[keep][::every]
    if not a.size:
        raise ScenarioError(f"{_W}sunlit: the orbit has no complete sunlit pass (shadow exit to entry) from "
                            f"first_start_h = {first:g} h in maneuver.duration_h = {duration_h:g} h (no eclipse: a "
                            "dawn-dusk or high-beta orbit); use arg_latitude_deg or period_h")
    if "length_h" in table:
        length = number(table["length_h"], _W + "length_h", positive=True)
        shortest = int(np.argmin(b - a))
        if length > b[shortest] - a[shortest] + 1e-9:
            raise ScenarioError(f"{_W}length_h: {length:g} h firings do not fit in the sunlit passes: pass "
                                f"{shortest + 1} (from {a[shortest]:.4g} h) lasts {b[shortest] - a[shortest]:.4g} h; "
                                "shorten length_h or leave it out (the whole pass)")
        b = a + length
    count = integer(table["count"], _W + "count", minimum=1) if "count" in table else a.size
    if count > a.size:
        raise ScenarioError(f"{_W}count: {count} firings every {every} sunlit pass(es) from {first:g} h need more "
                            f"than maneuver.duration_h = {duration_h:g} h ({a.size} fit)")
    return tuple((round(x * 3600.0) / 3600.0, round(y * 3600.0) / 3600.0) for x, y in zip(a[:count], b[:count]))


def _per_firing(t: dict, key: str, n: int, what: str, campaign: bool) -> tuple[float, ...]:
    """``maneuver.<key>``: one value per segment; in a campaign one number serves every firing."""
    v = t[key]
    if campaign and isinstance(v, (int, float)) and not isinstance(v, bool):
        v = [v] * n
    return number_list(v, f"maneuver.{key}", n, what)


def parse_maneuver(t: dict, orbit: Orbit) -> Maneuver:
    check_keys(t, table_keys("maneuver"), "maneuver.")
    if "duration_h" not in t:
        raise ScenarioError("maneuver.duration_h: required")
    T = number(t["duration_h"], "maneuver.duration_h", positive=True)
    campaign = "campaign" in t
    if campaign and "segments_h" in t:
        raise ScenarioError("maneuver: give segments_h (every firing) or a [maneuver.campaign] table (the "
                            "pattern), not both")
    if campaign:
        segs = expand_campaign(t["campaign"], T, orbit)
    elif "segments_h" not in t:
        raise ScenarioError("maneuver.segments_h: required (a list of [start, end] thrust-on intervals in hours), "
                            "or a [maneuver.campaign] table")
    else:
        segs = interval_list(t["segments_h"], "maneuver.segments_h")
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
        true_acc = _per_firing(t, "true_acceleration_um_s2", len(segs), "value", campaign)
    angles = {}
    for k in ("thrust_pitch_deg", "thrust_yaw_deg"):  # planned direction, oed.frames.thrust_direction_rsw
        angles[k] = _per_firing({k: [0.0] * len(segs), **t}, k, len(segs), "angle in degrees", campaign)
        for i, x in enumerate(angles[k]):
            if abs(x) > 90.0:
                raise ScenarioError(f"maneuver.{k}[{i}]: expected an angle in [-90, 90] deg, got {x:g}")
    return Maneuver(T, segs, true_acc, estimate_drag, **angles, **_thrust_model(t, len(segs)))


THRUST_MODELS = ("per-firing", "common")
"""``maneuver.thrust_model``: one thrust per firing only, or also their common thrust."""


def _thrust_model(t: dict, n: int) -> dict:
    """``thrust_model``, ``thrust_drift`` and ``firing_spread_um_s2`` checked."""
    model = t.get("thrust_model", "per-firing")
    if model not in THRUST_MODELS:
        raise ScenarioError(f"maneuver.thrust_model: expected one of {', '.join(THRUST_MODELS)}, got {model!r}")
    extra = [k for k in ("thrust_drift", "firing_spread_um_s2") if k in t]
    if model == "per-firing" and extra:
        raise ScenarioError(f"maneuver.{extra[0]}: applies to thrust_model = \"common\"")
    drift = t.get("thrust_drift")
    if drift is not None and not isinstance(drift, bool):
        raise ScenarioError(f"maneuver.thrust_drift: expected true or false, got {drift!r}")
    need = 3 if (drift if drift is not None else n >= 3) else 2
    if model == "common" and n < need:
        raise ScenarioError(f"maneuver.thrust_model: a common thrust{' and a drift' * (need == 3)} needs at least "
                            f"{need} firings (one more than its parameters, to test them), got {n}"
                            + ("; set maneuver.thrust_drift = false" if need == 3 and n == 2 else ""))
    spread = t.get("firing_spread_um_s2")
    if spread is not None:
        spread = number(spread, "maneuver.firing_spread_um_s2", nonneg=True)
    return {"thrust_model": model, "thrust_drift": drift, "firing_spread_um_s2": spread}


def check_firings(maneuver: Maneuver, inference: InferenceSettings, campaign: bool, plan: MeasurementPlan,
                   T_s: float) -> None:
    """Every firing at least one integration step long; a campaign with fewer parameters than fixes."""
    seg = maneuver.segments_s
    short = np.nonzero(seg[:, 1] - seg[:, 0] < inference.step_s - 1e-9)[0]
    if short.size:
        i = int(short[0])
        key = "maneuver.campaign.length_h" if campaign else f"maneuver.segments_h[{i}]"
        raise ScenarioError(f"{key}: a {(seg[i, 1] - seg[i, 0]):g} s firing is shorter than the integration step "
                            f"inference.step_s = {inference.step_s:g} s; lengthen it or shorten the step")
    if campaign:
        m = plan.count or (len(plan.times_s) if plan.times_s else int(T_s // (plan.interval_min * 60.0)) + 1)
        p = 6 + int(maneuver.estimate_drag) + maneuver.n_segments
        if p > m:
            raise ScenarioError(f"maneuver.campaign: {maneuver.n_segments} firings make {p} parameters (initial "
                                f"state, drag, one thrust per firing), more than the {m} fixes of [measurements]")
