"""Frames and time scales of measurement files, converted once at load time into the model's
frame and time axis (GCRF, seconds since the scenario epoch) with brahe's transformations.

**Frames** (:data:`FRAMES`): ``GCRF`` (also ``ICRF``), ``EME2000`` (also ``J2000``), ``TEME``,
the of-date ``TOD`` and ``MOD`` and the Earth-fixed ``ITRF`` (also ``ECEF``, ``WGS84``, any ``ITRFyyyy`` / ``ITRF-yy``
realisation and the IGS ones ``IGSyy`` / ``IGbyy``, which agree with each other and with
WGS-84 at the centimetre level, far below GPS noise).  A position and its covariance go to the
GCRF as ``r' = M r``, ``C' = M C M^T`` with ``M`` brahe's rotation at the fix's epoch
(``rotation_itrf_to_gcrf``, ``rotation_teme_to_gcrf``, ``rotation_eme2000_to_gcrf``,
``rotation_tod_to_gcrf``, ``rotation_mod_to_gcrf``) and the
Earth-orientation data brahe provides (:func:`oed.frames.brahe_with_eop`).

**Time scales** (:data:`TIME_SYSTEMS`): ``UTC``, ``GPS``, ``TAI``, ``TT`` and the others of
brahe's ``Epoch`` (``UT1``, ``TDB``, ``TCG``, ``TCB``, Galileo ``GST``, BeiDou ``BDT``); differences of epochs are SI seconds whatever the scale (GPS - UTC is
18 s in 2017-2025, TT - TAI 32.184 s), so the fixes land on the scenario's time axis exactly.
"""

from __future__ import annotations

import re
from datetime import datetime

import numpy as np

from oed.measurements.core import MeasurementFileError

__all__ = ["FRAMES", "TIME_SYSTEMS", "canonical_frame", "canonical_time_system", "parse_epoch",
           "resolve_declaration", "seconds_since", "to_gcrf"]

FRAMES = ("GCRF", "EME2000", "TEME", "TOD", "MOD", "ITRF")
"""The frames measurements may be given in (canonical names; see the module docstring for aliases)."""

TIME_SYSTEMS = ("UTC", "GPS", "TAI", "TT", "UT1", "TDB", "TCG", "TCB", "GST", "BDT")
"""The time scales epochs may be given in."""

_ALIASES = {"GCRF": "GCRF", "ICRF": "GCRF", "EME2000": "EME2000", "J2000": "EME2000", "TEME": "TEME",
            "TOD": "TOD", "MOD": "MOD",
            "ITRF": "ITRF", "ECEF": "ITRF", "WGS84": "ITRF", "WGS-84": "ITRF"}
_REALISATION = re.compile(r"^(ITRF-?\d{2,4}|IGS\d{2}|IGB\d{2}|ITR\d{2})$")
_ISO = re.compile(r"^(\d{4})-(\d{2})-(\d{2})[T ](\d{2}):(\d{2}):(\d{2})(?:\.(\d{1,9}))?(Z?)$")


def canonical_frame(name: str, where: str) -> str:
    """The canonical name (one of :data:`FRAMES`) of a declared frame.

    Args:
        name: as written (case-insensitive), e.g. ``"itrf"``, ``"ITRF2014"``, ``"J2000"``.
        where: the file and line (or option) for the message.

    Raises:
        MeasurementFileError: an unknown frame, naming ``where`` and the frames accepted.
    """
    key = str(name).strip().upper()
    if key in _ALIASES:
        return _ALIASES[key]
    if _REALISATION.match(key):
        return "ITRF"
    raise MeasurementFileError(f"{where}: unknown frame {name!r}; expected one of {', '.join(FRAMES)} "
                               "(or an alias: ICRF, J2000, ECEF, WGS84, ITRFyyyy, IGSyy)")


def canonical_time_system(name: str, where: str) -> str:
    """The canonical name (one of :data:`TIME_SYSTEMS`) of a declared time scale.

    Raises:
        MeasurementFileError: an unknown time scale, naming ``where``.
    """
    key = str(name).strip().upper()
    if key not in TIME_SYSTEMS:
        raise MeasurementFileError(f"{where}: unknown time system {name!r}; expected one of {', '.join(TIME_SYSTEMS)}")
    return key


def resolve_declaration(what: str, in_file: str | None, file_where: str, given: str | None) -> str | None:
    """The frame or time system of a file: the file's declaration, else the one given on the
    command line; the two disagreeing is an error.

    Args:
        what: ``"frame"`` or ``"time system"`` (for the message).
        in_file: the canonical value the file declares, or ``None``.
        file_where: the file and line of that declaration.
        given: the canonical value given by the caller (``--frame`` / ``--time-system``), or ``None``.

    Returns:
        The value, or ``None`` when neither declares one.
    """
    if in_file is not None and given is not None and in_file != given:
        raise MeasurementFileError(f"{file_where}: the file declares {what} {in_file} but {given} was given "
                                   f"(--{what.replace(' ', '-')}); remove the option or correct the file")
    return in_file if in_file is not None else given


def parse_epoch(text: str, time_system: str | None, where: str):
    """A brahe ``Epoch`` from an ISO 8601 date-time ``YYYY-MM-DDThh:mm:ss[.f...][Z]``.

    Args:
        text: the date-time (up to nanoseconds; a trailing ``Z`` means UTC).
        time_system: the declared time scale (:data:`TIME_SYSTEMS`), or ``None``.
        where: the file and line for messages.

    Returns:
        ``brahe.Epoch`` in that time scale.

    Raises:
        MeasurementFileError: not a date-time, an impossible date, a ``Z`` against another
            declared scale, or no time scale at all.
    """
    from oed.frames import brahe_with_eop  # lazily: frames imports casadi

    mt = _ISO.match(str(text).strip())
    if mt is None:
        raise MeasurementFileError(f"{where}: expected an ISO 8601 epoch YYYY-MM-DDThh:mm:ss[.fff], got {text!r}")
    y, mo, d, h, mi, s = (int(mt.group(k)) for k in range(1, 7))
    frac, zulu = mt.group(7) or "", mt.group(8) == "Z"
    if zulu and time_system not in (None, "UTC"):
        raise MeasurementFileError(f"{where}: epoch {text!r} ends in Z (UTC) but the time system is {time_system}")
    ts = "UTC" if zulu else time_system
    if ts is None:
        raise MeasurementFileError(f"{where}: epoch {text!r} has no time system: declare it in the file "
                                   f"('# time_system = GPS') or with --time-system ({', '.join(TIME_SYSTEMS)})")
    try:
        datetime(y, mo, d, h, mi, min(s, 59))
    except ValueError as exc:
        raise MeasurementFileError(f"{where}: epoch {text!r} is not a valid date-time ({exc})") from None
    if s > 59 and not (ts == "UTC" and s == 60):
        raise MeasurementFileError(f"{where}: epoch {text!r}: second {s} (only a UTC leap second may be 60)")
    bh = brahe_with_eop()
    ns = float(frac.ljust(9, "0")) if frac else 0.0
    return bh.Epoch(y, mo, d, h, mi, float(s), ns, time_system=getattr(bh, ts))


def seconds_since(epochs, reference) -> np.ndarray:
    """``(n,)`` SI seconds from the brahe ``Epoch`` ``reference`` to each of ``epochs``."""
    return np.array([float(e - reference) for e in epochs], dtype=float)


def _rotations_to_gcrf(frame: str, epochs) -> np.ndarray:
    from oed.frames import brahe_with_eop

    bh = brahe_with_eop()
    n = len(epochs)
    if frame == "GCRF":
        return np.broadcast_to(np.eye(3), (n, 3, 3))
    if frame == "EME2000":
        return np.broadcast_to(np.asarray(bh.rotation_eme2000_to_gcrf(), dtype=float), (n, 3, 3))
    rotate = {"ITRF": bh.rotation_itrf_to_gcrf, "TEME": bh.rotation_teme_to_gcrf, "TOD": bh.rotation_tod_to_gcrf,
              "MOD": bh.rotation_mod_to_gcrf}[frame]
    return np.asarray(rotate(list(epochs)), dtype=float).reshape(n, 3, 3)


def to_gcrf(frame: str, epochs, positions_m, covariance_m2=None) -> tuple[np.ndarray, np.ndarray | None]:
    """Positions (and per-fix covariances) in ``frame`` at ``epochs`` rotated to the GCRF.

    Args:
        frame: one of :data:`FRAMES`.
        epochs: ``(n,)`` brahe ``Epoch`` of the fixes.
        positions_m: ``(n, 3)`` positions in ``frame``, m.
        covariance_m2: ``(n, 3, 3)`` covariances in ``frame``, m^2 (NaN blocks stay NaN), or ``None``.

    Returns:
        ``(positions (n, 3), covariances (n, 3, 3) or None)`` in the GCRF: ``M r`` and ``M C M^T``.
    """
    r = np.asarray(positions_m, dtype=float)
    if r.shape[0] == 0:
        return r.reshape(0, 3), covariance_m2
    M = _rotations_to_gcrf(frame, epochs)
    out = np.einsum("nij,nj->ni", M, r)
    if covariance_m2 is None:
        return out, None
    C = np.asarray(covariance_m2, dtype=float)
    C = np.einsum("nij,njk,nlk->nil", M, C, M)
    return out, 0.5 * (C + np.swapaxes(C, 1, 2))
