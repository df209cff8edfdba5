"""A geomagnetic storm in the truth: NRLMSISE-00 drag at a raised Kp over a window of the arc.

**What brahe allows.**  brahe 1.8 reads time-varying space weather from a CSSI file
(``brahe.FileSpaceWeatherProvider.from_file``, eight 3-hourly Kp / ap per day), and
``get_global_ap`` returns the 3-hourly value; but its NRLMSISE-00
(``density_nrlmsise00_geod``) runs with every switch at 1, so the model takes the *daily*
Ap (``ap_array[0]``) and ignores the 3-hourly history.  Measured (400 km, F10.7 150, a file
with Kp 7 from 06 to 12 UTC and Kp 3 otherwise): the density at 07 UTC equals the static
provider's at Ap 44 (the day's mean, 4.226e-12 against 4.231e-12 kg/m^3), not at ap 132
(5.829e-12), and so does every other hour of that day.  A storm inside a 16 h arc that
starts at 00 UTC is therefore indistinguishable from a quiet day at a higher Kp.

**What this module does instead.**  Within the window the truth's density is the
NRLMSISE-00 density at the storm's Kp (ap from :func:`inference.dynamics.atmosphere.kp_to_ap`,
Kp 7 -> ap 132; the same F10.7): brahe's own drag term stays at the quiet Kp and the
control input adds ``accel_drag(x, w(t) (rho_storm - rho_quiet))`` (drag is linear in the
density), with both densities from ``brahe.density_nrlmsise00`` under the two static
providers.  ``w`` is 1 inside the window and ramps on and off with a raised cosine over
:data:`RAMP_S` outside it, so the integrator never steps across a jump (the truth's thrust
switches show what a step does to an RKF78 arc).  The truth's reported mean drag
(``TruthResult.mean_along_track_drag_um_s2``) is evaluated at the quiet Kp: it leaves the
storm's excess out.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from inference.truth.forces import ForceToggles

__all__ = ["RAMP_S", "check_storm", "storm_weight", "storm_drag"]

RAMP_S = 1800.0
"""Raised-cosine onset and recovery of the storm's extra density, s (outside the window)."""


def check_storm(kp: float | None, window_s) -> None:
    """Validate a storm: ``kp`` in 0..9 (``None``: no storm), ``window_s`` = (start, end) s, end > start."""
    if kp is None:
        return
    if not 0.0 <= kp <= 9.0:
        raise ValueError(f"storm_kp: expected 0..9, got {kp:g}")
    if len(window_s) != 2 or not window_s[1] > window_s[0]:
        raise ValueError(f"storm_window_s: expected (start, end) in s with end > start, got {tuple(window_s)}")


def storm_weight(t_s: float, window_s) -> float:
    """``w(t)``: 1 inside ``window_s``, a raised cosine over :data:`RAMP_S` before and after, 0 beyond."""
    a, b = window_s
    d = max(a - t_s, t_s - b, 0.0)
    return 0.0 if d >= RAMP_S else 0.5 * (1.0 + math.cos(math.pi * d / RAMP_S))


def storm_drag(forces: "ForceToggles", epoch, quiet: tuple | None):
    """The storm's extra drag as a term of the truth's control input.

    Args:
        forces: the toggles (``storm_kp``, ``storm_window_s``; drag on, NRLMSISE-00).
        epoch: brahe ``Epoch`` of t = 0.
        quiet: the installed static space weather ``(f107, f107a, kp, ap)``.

    Returns:
        ``extra(t, x, p) -> (3,)`` GCRF acceleration, m/s^2 (``p`` the propagator
        parameters ``[mass, drag area, Cd, ...]``), or ``None`` without a storm.

    Raises:
        ValueError: a storm with drag off or another density model, without the epoch, or
            before the truth's space weather is installed (:func:`inference.dynamics.atmosphere.set_space_weather`).
    """
    if forces.storm_kp is None:
        return None
    import brahe as bh

    from inference.dynamics import atmosphere as fm

    if not (forces.drag and forces.drag_scale > 0 and forces.drag_model == "nrlmsise00"):
        raise ValueError("storm_kp: a storm raises the NRLMSISE-00 density; it needs drag on with drag_model "
                         "'nrlmsise00'")
    if quiet is None or epoch is None:
        raise ValueError("storm_kp: needs the epoch and the truth's quiet space weather (set_space_weather) first")
    f107, f107a, kp_quiet, _ = quiet
    window = tuple(float(v) for v in forces.storm_window_s)

    def extra(t, x, p):
        w = storm_weight(float(t), window)
        if w == 0.0:
            return np.zeros(3)
        e = epoch + float(t)
        rot = bh.rotation_eci_to_ecef(e)
        r_ecef = rot @ np.asarray(x[:3], dtype=float)
        fm.set_space_weather(f107, f107a, forces.storm_kp)
        rho_storm = bh.density_nrlmsise00(e, r_ecef)
        fm.set_space_weather(f107, f107a, kp_quiet)
        rho_quiet = bh.density_nrlmsise00(e, r_ecef)
        return np.asarray(bh.accel_drag(np.asarray(x[:6], dtype=float), w * (rho_storm - rho_quiet), float(p[0]),
                                        float(p[1]), float(p[2]), rot), dtype=float)

    return extra
