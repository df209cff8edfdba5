"""Measured positions: reading and writing the files the inference consumes.

Two formats are read by :func:`read_measurements`:

* the native CSV, header ``time_s,x_m,y_m,z_m``: seconds since the scenario epoch and
  inertial (GCRF/EME2000) positions in metres, one measurement per row (``#`` comment
  lines and blank lines are skipped);
* a CCSDS Orbit Ephemeris Message (KVN, XML or JSON, parsed by ``brahe.ccsds.OEM``),
  whose states are taken as position measurements (velocities are ignored); times are
  converted to seconds since the scenario epoch (or since the first state when no
  scenario is given).

These are the observations lambda* of Eq. 3 of seed 000 (Cartesian positions at the
measurement times).  Every bad input raises :class:`MeasurementFileError` (a
``ValueError``) naming the file and, where there is one, the line: non-numeric or NaN
values, a wrong header, unsorted or duplicate times, positions that look like kilometres,
times outside the maneuver ``[0, T]`` and too few rows.  Nothing is silently dropped.

:func:`check_times` is the one validator of measurement times, used for these files, for
the scenario's ``measurements.times_s``, for schedule files and for the truth simulator.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from oed.scenario import Scenario

__all__ = [
    "CSV_HEADER",
    "MeasurementFileError",
    "check_times",
    "MeasuredPositions",
    "measurement_vector",
    "read_measurements",
    "write_measurements_csv",
    "write_measurements_oem",
]

CSV_HEADER = ("time_s", "x_m", "y_m", "z_m")
MIN_ROWS = 2  # seed 000's velocity prior needs a two-point fit
KM_LIKE_NORM_M = 1.0e5  # |r| below this is a position in km, not m (LEO..GEO in km < 5e4)
MIN_RADIUS_M = 6.0e6  # below this (and above KM_LIKE_NORM_M) the point is inside the Earth
TIME_TOLERANCE_S = 1e-6
INERTIAL_FRAMES = ("GCRF", "EME2000", "ICRF", "J2000")


class MeasurementFileError(ValueError):
    """A measurement file is unreadable or holds a bad row (the message names file and line)."""


@dataclass(frozen=True)
class MeasuredPositions:
    """Position measurements (Eq. 3 of seed 000).

    Attributes:
        times_s: (m,) measurement times, seconds since the scenario epoch, strictly increasing.
        positions_m: (m, 3) inertial (GCRF/EME2000) positions, metres.
        source: where they came from (file path or a description).
        epoch: the epoch the times count from, if the file carries one (OEM), UTC.
    """

    times_s: np.ndarray
    positions_m: np.ndarray
    source: str = "<memory>"
    epoch: datetime | None = None

    @property
    def count(self) -> int:
        """Number of measurements m."""
        return int(self.times_s.size)

    def measurement_vector(self) -> np.ndarray:
        """The stacked vector ``[x(t1..tm), y(t1..tm), z(t1..tm)]`` of Eq. 3 of seed 000.

        Returns:
            ``(3m,)`` positions, m (:func:`measurement_vector`).
        """
        return measurement_vector(self.positions_m)


def measurement_vector(positions_m) -> np.ndarray:
    """Stack positions into the measurement vector of seed 000 Eq. 3.

    Args:
        positions_m: ``(..., m, 3)`` positions, m.

    Returns:
        ``(..., 3m)`` in the order ``[x(t1..tm), y(t1..tm), z(t1..tm)]``, m.
    """
    P = np.asarray(positions_m, dtype=float)
    return np.swapaxes(P, -1, -2).reshape(*P.shape[:-2], 3 * P.shape[-2])


def check_times(times_s, name: str = "times_s", *, min_count: int = 1, duration_s: float | None = None,
                nonnegative: bool = True, where=None, error: type = ValueError) -> np.ndarray:
    """The one validator of measurement times (s since the scenario epoch).

    Checks, in this order: convertible to a 1-D float array, at least ``min_count``
    entries, finite, ``>= 0``, strictly increasing, and (with ``duration_s``) inside the
    maneuver ``[0, duration_s]`` (tolerance :data:`TIME_TOLERANCE_S`).

    Args:
        times_s: the times.
        name: what to call them in messages (a key, an option or a file name).
        min_count: fewest times accepted.
        nonnegative: reject times before the epoch (off for files read without a scenario).
        duration_s: the maneuver length T, or ``None`` for no upper limit.
        where: optional per-entry labels for messages (e.g. ``["line 2", ...]``, giving
            ``"NAME: line 2: ..."``); default ``NAME[i]`` (0-based, as a TOML key).
        error: exception class raised (a ``ValueError`` subclass).

    Returns:
        The times as a float array of shape ``(m,)``.

    Example:
        >>> check_times([0.0, 600.0, 600.0])
        Traceback (most recent call last):
        ...
        ValueError: times_s[2]: duplicate time: 600 s after 600 s (times must be strictly increasing)
    """
    try:
        t = np.asarray(times_s, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise error(f"{name}: expected an array of times in seconds, got {times_s!r}") from None
    label = (lambda i: f"{name}: {where[i]}") if where is not None else (lambda i: f"{name}[{i}]")
    if t.size < min_count:
        raise error(f"{name}: only {t.size} time(s); at least {min_count} are needed")
    bad = np.nonzero(~np.isfinite(t))[0]
    if bad.size:
        raise error(f"{label(int(bad[0]))}: NaN or infinite time")
    neg = np.nonzero(t < -TIME_TOLERANCE_S)[0] if nonnegative else ()
    if len(neg):
        i = int(neg[0])
        raise error(f"{label(i)}: time {t[i]:g} s is before the scenario epoch (times must be >= 0 s)")
    gaps = np.diff(t)
    back = np.nonzero(gaps <= 0.0)[0]
    if back.size:
        i = int(back[0]) + 1
        kind = "duplicate time" if gaps[i - 1] == 0.0 else "time goes backwards"
        raise error(f"{label(i)}: {kind}: {t[i]:g} s after {t[i - 1]:g} s (times must be strictly increasing)")
    if duration_s is not None:
        out = np.nonzero(t > duration_s + TIME_TOLERANCE_S)[0]
        if out.size:
            i = int(out[0])
            raise error(f"{label(i)}: time {t[i]:g} s lies outside the maneuver [0, {duration_s:g}] s")
    return t


def _validate(
    times_s: np.ndarray,
    positions_m: np.ndarray,
    where: list[str],
    source: str,
    scenario: "Scenario | None",
    min_rows: int,
) -> None:
    """Check the rows; ``where[i]`` names row ``i`` in messages (e.g. ``"line 7"``)."""
    bad = np.nonzero(~np.all(np.isfinite(positions_m), axis=1))[0]
    if bad.size:
        raise MeasurementFileError(f"{source}: {where[int(bad[0])]}: NaN or infinite position")
    try:
        check_times(times_s, source, min_count=min_rows, where=where, nonnegative=scenario is not None,
                    duration_s=None if scenario is None else scenario.maneuver.duration_s, error=MeasurementFileError)
    except MeasurementFileError as exc:
        if scenario is not None and "outside the maneuver" in str(exc):
            raise MeasurementFileError(f"{exc} of scenario '{scenario.name}'") from None
        raise
    norms = np.linalg.norm(positions_m, axis=1)
    km = np.nonzero(norms < KM_LIKE_NORM_M)[0]
    if km.size:
        i = int(km[0])
        raise MeasurementFileError(
            f"{source}: {where[i]}: |r| = {norms[i]:.6g}, which looks like kilometres; "
            f"positions must be in metres (x_m, y_m, z_m)"
        )
    low = np.nonzero(norms < MIN_RADIUS_M)[0]
    if low.size:
        i = int(low[0])
        raise MeasurementFileError(
            f"{source}: {where[i]}: |r| = {norms[i]:.6g} m is inside the Earth"
        )


def _read_csv(path: Path, text: str) -> tuple[np.ndarray, np.ndarray, list[str]]:
    header_seen = False
    times: list[float] = []
    rows: list[list[float]] = []
    where: list[str] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        fields = [f.strip() for f in line.split(",")]
        if not header_seen:
            if tuple(fields) != CSV_HEADER:
                raise MeasurementFileError(
                    f"{path}: line {lineno}: expected the header '{','.join(CSV_HEADER)}', got {line!r}"
                )
            header_seen = True
            continue
        if len(fields) != 4:
            raise MeasurementFileError(
                f"{path}: line {lineno}: expected 4 comma-separated values (time_s,x_m,y_m,z_m), "
                f"got {len(fields)}: {line!r}"
            )
        try:
            vals = [float(f) for f in fields]
        except ValueError:
            raise MeasurementFileError(f"{path}: line {lineno}: non-numeric value in {line!r}") from None
        times.append(vals[0])
        rows.append(vals[1:])
        where.append(f"line {lineno}")
    if not header_seen:
        raise MeasurementFileError(f"{path}: empty file; expected the header '{','.join(CSV_HEADER)}'")
    return np.asarray(times, dtype=float), np.asarray(rows, dtype=float).reshape(-1, 3), where


# --------------------------------------------------------------------------------------
# CCSDS OEM (through brahe)
# --------------------------------------------------------------------------------------

_KVN_DATA_LINE = re.compile(r"^\s*\d{4}-(\d{2}-\d{2}|\d{3})T")


def _looks_like_oem(text: str) -> bool:
    head = text.lstrip()[:4096]
    return "CCSDS_OEM_VERS" in head or head.startswith("<") or head.startswith("{")


def _read_oem(path: Path, text: str, scenario: "Scenario | None"):
    from brahe.ccsds import OEM

    from oed.frames import brahe_epoch  # lazily: frames imports casadi

    try:
        oem = OEM.from_str(text)
    except Exception as exc:  # brahe raises its own error types
        raise MeasurementFileError(f"{path}: not a readable CCSDS OEM: {exc}") from None
    # map state index -> KVN line number for messages (XML/JSON: state index only)
    data_lines = [i for i, ln in enumerate(text.splitlines(), start=1) if _KVN_DATA_LINE.match(ln)]
    epochs = []
    positions = []
    for k, seg in enumerate(oem.segments):
        frame = str(seg.ref_frame).upper()
        if frame not in INERTIAL_FRAMES:
            raise MeasurementFileError(
                f"{path}: segment {k + 1}: REF_FRAME = {seg.ref_frame}; expected an inertial frame "
                f"({', '.join(INERTIAL_FRAMES)})"
            )
        center = str(seg.center_name).upper()
        if center != "EARTH":
            raise MeasurementFileError(f"{path}: segment {k + 1}: CENTER_NAME = {seg.center_name}; expected EARTH")
        for sv in seg.states:
            epochs.append(sv.epoch)
            positions.append(np.asarray(sv.position, dtype=float))
    n = len(epochs)
    if len(data_lines) == n:
        where = [f"line {ln}" for ln in data_lines]
    else:
        where = [f"state {i + 1}" for i in range(n)]
    if n == 0:
        return np.zeros(0), np.zeros((0, 3)), where, None
    if scenario is not None:
        ref = brahe_epoch(scenario.orbit.epoch)
        ref_dt = scenario.orbit.epoch
    else:
        ref = epochs[0]
        ref_dt = ref.to_pydatetime()  # timezone-aware UTC
    times = np.array([float(e - ref) for e in epochs])
    return times, np.vstack(positions), where, ref_dt


def read_measurements(
    path: str | Path, scenario: "Scenario | None" = None, *, min_rows: int = MIN_ROWS
) -> MeasuredPositions:
    """Read position measurements from the native CSV or a CCSDS OEM file.

    Args:
        path: the file; the format is detected from the content (``CCSDS_OEM_VERS`` / XML /
            JSON means OEM, anything else is read as the native CSV ``time_s,x_m,y_m,z_m``).
        scenario: when given, times must lie in the maneuver ``[0, T]`` (s), and OEM epochs
            are converted to seconds since ``scenario.orbit.epoch``.
        min_rows: fewest measurements accepted (default 2).

    Returns:
        :class:`MeasuredPositions` with ``times_s`` (m,) in s and ``positions_m`` (m, 3) in m.

    Raises:
        FileNotFoundError: no such file.
        MeasurementFileError: (a ValueError) a bad header or row; the message names the file
            and the line.

    Example:
        >>> m = read_measurements("measurements.csv", load_scenario("seed000-example"))  # doctest: +SKIP
        >>> m.positions_m.shape  # doctest: +SKIP
        (97, 3)
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"measurement file {path}: no such file")
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise MeasurementFileError(f"{path}: not a text file (expected CSV or CCSDS OEM)") from None
    epoch = None
    if _looks_like_oem(text):
        times, pos, where, epoch = _read_oem(path, text, scenario)
    else:
        times, pos, where = _read_csv(path, text)
    _validate(times, pos, where, str(path), scenario, min_rows)
    if scenario is not None:
        epoch = scenario.orbit.epoch
    return MeasuredPositions(times, pos, str(path), epoch)


def _check_arrays(times_s, positions_m) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(times_s, dtype=float).reshape(-1)
    p = np.asarray(positions_m, dtype=float)
    if p.shape != (t.size, 3):
        raise ValueError(f"positions_m: expected shape ({t.size}, 3) to match times_s, got {p.shape}")
    return t, p


def write_measurements_csv(path: str | Path, times_s, positions_m) -> Path:
    """Write measurements as the native CSV (header ``time_s,x_m,y_m,z_m``).

    Args:
        path: output file.
        times_s: (m,) seconds since the scenario epoch.
        positions_m: (m, 3) inertial positions, metres.

    Returns:
        The path written.  Values are written with 17 significant digits (round-trip exact).
    """
    t, p = _check_arrays(times_s, positions_m)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [",".join(CSV_HEADER)]
    lines += [f"{ti!r},{x!r},{y!r},{z!r}" for ti, (x, y, z) in zip(t.tolist(), p.tolist())]
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(path)
    return path


def write_measurements_oem(
    path: str | Path,
    times_s,
    positions_m,
    epoch: datetime,
    *,
    velocities_m_s=None,
    object_name: str = "SPACECRAFT",
    object_id: str = "UNKNOWN",
    originator: str = "thrust-oed",
    fmt: str = "KVN",
) -> Path:
    """Write measurements as a CCSDS OEM (GCRF, UTC) through ``brahe.ccsds.OEM``.

    Args:
        path: output file.
        times_s: (m,) seconds since ``epoch``.
        positions_m: (m, 3) GCRF positions, metres (KVN stores km with 6 decimals: 1 mm).
        epoch: UTC datetime the times count from.
        velocities_m_s: (m, 3) velocities, m/s; OEM requires them, so when omitted they are
            finite-difference estimates from the positions (``numpy.gradient``).
        fmt: ``"KVN"``, ``"XML"`` or ``"JSON"``.

    Returns:
        The path written.
    """
    from brahe.ccsds import OEM

    from oed.frames import brahe_epoch  # lazily: frames imports casadi

    t, p = _check_arrays(times_s, positions_m)
    if velocities_m_s is None:
        v = np.gradient(p, t, axis=0) if t.size > 1 else np.zeros_like(p)
    else:
        v = np.asarray(velocities_m_s, dtype=float).reshape(p.shape)
    ref = brahe_epoch(epoch)
    oem = OEM(originator=originator)
    oem.add_segment(
        object_name=object_name,
        object_id=object_id,
        center_name="EARTH",
        ref_frame="GCRF",
        time_system="UTC",
        start_time=ref + float(t[0]),
        stop_time=ref + float(t[-1]),
    )
    seg = oem.segments[0]
    for ti, pi, vi in zip(t.tolist(), p.tolist(), v.tolist()):
        seg.add_state(epoch=ref + ti, position=pi, velocity=vi)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(oem.to_string(fmt))
    return path
