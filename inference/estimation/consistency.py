"""The data gate: do the measured positions belong to the scenario's orbit and epoch?

Run before every fit (:func:`inference.estimation.observations.observations`, so every
method, ``montecarlo`` and ``verify --model full``; ``diagnose`` calls it itself).  The
scenario's initial orbit is propagated under two-body + J2
(:func:`inference.estimation.priors.propagate_two_body_j2`) to the measurement times and
compared with the measured positions, in this order, each failure naming its likely cause:

1. **radius**: the median measured |r| against the orbit's radius range; ~1/1000 of it is
   kilometres given as metres, ~1000x is millimetres, anything else another orbit;
2. **rate along the orbit**: the angle the fixes advance along the orbit per given second
   (over pairs of fixes less than half a revolution apart) against the orbit's: 60x is
   minutes given as seconds, 3600x hours, 1/1000 milliseconds, another factor another orbit;
3. **orbit plane**: the normal of the measured positions (their least-squares plane)
   against that of the orbit at the same times; more than :data:`PLANE_TOLERANCE_DEG` apart
   is the data of another spacecraft (no thrust tilts a plane by that much in a day);
4. **phase along the orbit**: each fix's along-track angle from the scenario's orbit at
   its time.  Allowed: :data:`PHASE_BASE_TOLERANCE_M` plus the along-track drift
   ``1.5 A t^2`` that the largest acceleration the prior admits (``A`` = the upper ends of
   ``inference.thrust_range_um_s2`` and ``drag_range_um_s2``) can build up.  Fixes off
   from the first 10 min are a time-origin (epoch) offset of ``angle / n`` seconds; fixes
   that start on the orbit and drift off are another orbit.

What the gate cannot see: an epoch that is wrong while the elements are right for the data
(the orbit is the same in the inertial frame; only the Earth under it turns).  That shows
after the fit, as a FAILED verdict (:mod:`inference.estimation.verdicts`).
"""

from __future__ import annotations

import math

import numpy as np

from inference.estimation.priors import two_body_j2_acceleration
from oed.frames import initial_state_eci
from oed.scenario import Scenario

__all__ = ["InconsistentMeasurements", "PLANE_TOLERANCE_DEG", "PHASE_BASE_TOLERANCE_M", "RATE_TOLERANCE",
           "RADIUS_TOLERANCE_M", "reference_orbit", "check_orbit_consistency"]

RADIUS_TOLERANCE_M = 50e3
"""Allowed distance of the median measured radius from the orbit's radius range, m (J2
short-period terms and a thrust-raised orbit move it by a few km)."""
PLANE_TOLERANCE_DEG = 1.0
"""Allowed angle between the measured and the scenario's orbit planes, deg (40 um/s^2 of
cross-track thrust for 16 h tilts the plane by 0.02 deg)."""
RATE_TOLERANCE = 0.05
"""Allowed relative difference between the measured and the scenario's angular rate."""
PHASE_BASE_TOLERANCE_M = 50e3
"""Along-track miss allowed at t = 0, m (about 7 s of orbit at 7.6 km/s), before the drift
of the accelerations the prior admits."""

_UNIT_FACTORS = ((60.0, "the times look like minutes, not seconds"),
                 (3600.0, "the times look like hours, not seconds"),
                 (86400.0, "the times look like days, not seconds"),
                 (1e-3, "the times look like milliseconds, not seconds"))
_KNOWN_OFFSETS_S = ((18.0, "GPS time against UTC"), (37.0, "TAI against UTC"), (19.0, "TAI against GPS time"))


class InconsistentMeasurements(ValueError):
    """Measured positions that cannot belong to the scenario's orbit and epoch; the
    message names the data, what was measured and the likely cause."""


def reference_orbit(scenario: Scenario, times_s) -> np.ndarray:
    """The scenario's initial orbit (``orbit`` elements at ``orbit.epoch``) propagated under
    two-body + J2 to ``times_s``.

    Args:
        scenario: the scenario.
        times_s: ``(m,)`` increasing times, s since the epoch.

    Returns:
        ``(m, 6)`` inertial (GCRF) states, m and m/s.
    """
    t = np.asarray(times_s, dtype=float).reshape(-1)
    x0 = initial_state_eci(scenario.orbit)
    if t[-1] <= 0.0:
        return np.tile(x0, (t.size, 1))
    ends = np.concatenate([[0.0], t[t > 0]])
    from scipy.integrate import solve_ivp  # here: its import costs 0.3 s of every command's start

    sol = solve_ivp(lambda _t, y: np.concatenate([y[3:], two_body_j2_acceleration(y[:3])]), (0.0, float(t[-1])),
                    x0, method="DOP853", rtol=1e-10, atol=1e-6, t_eval=ends)
    if not sol.success:  # pragma: no cover - smooth dynamics
        raise RuntimeError(f"two-body + J2 propagation failed: {sol.message}")
    out = np.tile(x0, (t.size, 1))
    out[t > 0] = sol.y[:, 1:].T
    return out


def _plane_normal(r: np.ndarray) -> np.ndarray | None:
    """Unit normal of the least-squares plane through the origin and the positions, oriented
    with the motion; ``None`` when the positions do not span a plane."""
    if r.shape[0] < 3:
        return None
    _, s, vt = np.linalg.svd(r, full_matrices=False)
    if s[1] < 1e-3 * s[0]:
        return None
    n = vt[2]
    h = np.cross(r[:-1], r[1:]).sum(axis=0)
    return -n if np.dot(n, h) < 0 else n


def _phase(r: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    return np.arctan2(r @ q, r @ p)


def check_orbit_consistency(scenario: Scenario, times_s, positions_m, source: str = "measurements") -> dict:
    """The gate (module docstring): the measured positions against the scenario's orbit.

    Args:
        scenario: the scenario the data should belong to.
        times_s: ``(m,)`` increasing measurement times, s since ``orbit.epoch``.
        positions_m: ``(m, 3)`` finite GCRF positions, m.
        source: the data's name in messages (a file name).

    Returns:
        dict of what was measured: ``radius_m`` (median), ``radius_range_m``,
        ``rate_ratio``, ``plane_angle_deg``, ``phase_offset_s`` (the along-track offset of
        the fixes of the first 10 min, as time; > 0 ahead of the orbit), ``max_miss_m`` and
        ``max_miss_over_tolerance`` (the worst fix's along-track miss over its allowance).

    Raises:
        InconsistentMeasurements: naming ``source``, the measured numbers and the likely cause.
    """
    t = np.asarray(times_s, dtype=float).reshape(-1)
    r = np.asarray(positions_m, dtype=float).reshape(-1, 3)
    orbit = scenario.orbit
    where = f"{source}: the data do not belong to scenario '{scenario.name}'"
    a, e = orbit.semi_major_axis_m, orbit.eccentricity
    r_lo, r_hi = a * (1 - e), a * (1 + e)
    radius = float(np.median(np.linalg.norm(r, axis=1)))
    out = {"radius_m": radius, "radius_range_m": [r_lo, r_hi]}
    if not r_lo - RADIUS_TOLERANCE_M <= radius <= r_hi + RADIUS_TOLERANCE_M:
        ratio = radius / a
        cause = ("the positions look like kilometres, not metres" if 5e-4 < ratio < 2e-3 else
                 "the positions look like millimetres, not metres" if 5e2 < ratio < 2e3 else
                 "another orbit or spacecraft")
        raise InconsistentMeasurements(f"{where}: their median radius is {radius / 1e3:.6g} km, the orbit's "
                                       f"{r_lo / 1e3:.6g}..{r_hi / 1e3:.6g} km: {cause}")
    ref = reference_orbit(scenario, t)
    h_ref = np.cross(ref[0, :3], ref[0, 3:])
    h_ref /= np.linalg.norm(h_ref)
    p = ref[0, :3] / np.linalg.norm(ref[0, :3])
    q = np.cross(h_ref, p)
    wrap = lambda x: (x + math.pi) % (2 * math.pi) - math.pi  # noqa: E731
    step_ref = wrap(np.diff(_phase(ref[:, :3], p, q)))
    good = (np.abs(step_ref) < 0.9 * math.pi) & (np.diff(t) > 0)  # pairs less than ~half a revolution apart
    if np.count_nonzero(good) >= 2 and abs(step_ref[good].sum()) > 0:
        step_meas = wrap(np.diff(_phase(r, p, q)))
        ratio = float(step_meas[good].sum() / step_ref[good].sum())
        out["rate_ratio"] = ratio
        if abs(ratio - 1.0) > RATE_TOLERANCE:
            cause = next((c for f, c in _UNIT_FACTORS if abs(ratio / f - 1.0) < 0.1),
                         "another orbit (semi-major axis) or another spacecraft")
            dt = np.diff(t)[good].sum()
            raise InconsistentMeasurements(
                f"{where}: they go round the orbit {ratio:.4g} times as fast as the scenario's orbit over the given "
                f"times ({step_meas[good].sum() / dt:.4g} against {step_ref[good].sum() / dt:.4g} rad/s): {cause} "
                "(time_s must be seconds since orbit.epoch)")
    n_meas = _plane_normal(r)
    n_ref = _plane_normal(ref[:, :3])
    if n_meas is not None and n_ref is not None:
        angle = math.degrees(math.acos(float(np.clip(n_meas @ n_ref, -1.0, 1.0))))
        out["plane_angle_deg"] = angle
        if angle > PLANE_TOLERANCE_DEG:
            inc = math.degrees(math.acos(float(np.clip(n_meas[2], -1.0, 1.0))))
            raise InconsistentMeasurements(
                f"{where}: their orbit plane is {angle:.3g} deg from the scenario's (measured inclination "
                f"{inc:.4g} deg, the scenario's {orbit.inclination_deg:.4g} deg): the data of another spacecraft, "
                f"or another orbit.raan_deg / inclination_deg")
    h_t = np.cross(ref[:, :3], ref[:, 3:])
    h_t /= np.linalg.norm(h_t, axis=1)[:, None]
    du = np.arctan2(np.einsum("ij,ij->i", np.cross(ref[:, :3], r), h_t), np.einsum("ij,ij->i", ref[:, :3], r))
    miss = np.abs(du) * np.linalg.norm(ref[:, :3], axis=1)
    s = scenario.inference
    accel = (max(abs(x) for x in s.thrust_range_um_s2) + max(abs(x) for x in s.drag_range_um_s2)) * 1e-6
    tol = PHASE_BASE_TOLERANCE_M + 1.5 * accel * t**2
    n_rad_s = orbit.mean_motion_rad_s
    worst = int(np.argmax(miss / tol))
    offset_s = float(np.median(du[t <= t[0] + 600.0])) / n_rad_s  # the first fixes, before any drift
    out.update({"phase_offset_s": offset_s, "max_miss_m": float(miss[worst]),
                "max_miss_over_tolerance": float(miss[worst] / tol[worst])})
    if miss[worst] > tol[worst]:
        head = (f"{where}: the fix at t = {t[worst]:g} s is {miss[worst] / 1e3:.4g} km along the orbit from the "
                f"scenario's orbit at that time (allowed {tol[worst] / 1e3:.4g} km)")
        first = t <= t[0] + 600.0
        if np.any(miss[first] > tol[first]):  # off from the start: the time origin
            side, origin = ("ahead of", "after") if offset_s > 0 else ("behind", "before")
            known = next((f"; {k}?" for o, k in _KNOWN_OFFSETS_S if abs(abs(offset_s) - o) < 1.5), "")
            raise InconsistentMeasurements(
                f"{head}; the fixes run {abs(offset_s):.4g} s ({abs(offset_s) / 60:.3g} min) {side} it from the "
                f"start: an epoch offset, the data's time origin about {abs(offset_s):.4g} s {origin} orbit.epoch "
                f"(modulo the {orbit.period_s / 60:.4g} min period{known}), or orbit.mean_anomaly_deg is for another "
                "time")
        raise InconsistentMeasurements(
            f"{head}; the fixes start on it and drift away: another orbit (semi-major axis), the data of another "
            "spacecraft, or an acceleration beyond the prior's inference.thrust_range_um_s2 / drag_range_um_s2")
    return out
