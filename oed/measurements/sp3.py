"""A small strict reader of SP3-c and SP3-d precise-orbit files (the IGS "Extended Standard
Product 3" format), one satellite at a time.

No maintained PyPI reader fits: ``georinex`` reads SP3 into ``xarray`` (not a dependency here)
without line-numbered errors; ``sp3`` downloads and interpolates.  The fields read (columns
are 1-based, as in the format description):

* line 1: ``#c`` / ``#d``, the coordinate system (columns 47-51, e.g. ``IGS14``, ``ITRF``);
* the ``+`` lines: the satellite ids (columns 10-60, 17 ids of 3 characters per line);
* the first ``%c`` line: the time system (columns 10-12: ``GPS``, ``UTC``, ``TAI``, ``BDT``,
  ``GAL`` (Galileo GST), ``QZS`` and ``IRN`` (both steered to GPS time); the SP3-c placeholder
  ``ccc`` means GPS; ``GLO`` (UTC(SU) + 3 h) is refused);
* the first ``%f`` line: the base of the position standard deviations (columns 4-13, mm);
* ``*`` epoch lines (year 4-7, month 9-10, day 12-13, hour 15-16, minute 18-19, second 21-31);
* ``P`` records of the chosen satellite: x, y, z in km (columns 5-18, 19-32, 33-46) and the
  optional standard-deviation exponents (62-63, 65-66, 68-69: sigma = base^n mm);
* ``EOF``.  Velocity (``V``) and correlation (``EP`` / ``EV``) records are skipped.

Every malformed line raises :class:`oed.measurements.MeasurementFileError` naming the file and
the line; a position of exactly 0, 0, 0 (the format's "bad or absent") is an error, not dropped.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from oed.measurements.conversion import (
    canonical_frame,
    canonical_time_system,
    parse_epoch,
)
from oed.measurements.core import MeasurementFileError

__all__ = ["looks_like_sp3", "read_sp3"]

KM_TO_M = 1000.0


def looks_like_sp3(text: str) -> bool:
    """Whether ``text`` starts like an SP3-c or SP3-d file."""
    return text[:2] in ("#c", "#d")


def _field(line: str, a: int, b: int) -> str:
    """Columns ``a..b`` (1-based, inclusive) of ``line``, stripped."""
    return line[a - 1:b].strip()


def _number(line: str, a: int, b: int, where: str, what: str) -> float:
    text = _field(line, a, b)
    try:
        return float(text)
    except ValueError:
        raise MeasurementFileError(f"{where}: expected {what} in columns {a}-{b}, got {text!r}") from None


def _epoch(line: str, where: str, time_system: str):
    parts = [_field(line, a, b) for a, b in ((4, 7), (9, 10), (12, 13), (15, 16), (18, 19), (21, 31))]
    try:
        y, mo, d, h, mi = (int(p) for p in parts[:5])
        sec = float(parts[5])
    except ValueError:
        raise MeasurementFileError(f"{where}: expected an epoch 'YYYY MM DD hh mm ss.ssssssss', got {line!r}") from None
    whole = int(sec)
    frac = f"{sec - whole:.9f}"[2:]
    return parse_epoch(f"{y:04d}-{mo:02d}-{d:02d}T{h:02d}:{mi:02d}:{whole:02d}.{frac}", time_system, where)


def read_sp3(path: Path, text: str, satellite: str | None = None) -> dict:
    """Read the positions of one satellite from an SP3-c/d file.

    Args:
        path: the file (for messages).
        text: its content.
        satellite: the satellite id (``"L51"``, ``"G01"``); optional when the file holds one.

    Returns:
        ``{"epochs", "positions_m" (m, 3) in the file's frame, "sigma_m" (m, 3) (NaN where the
        record has no exponents), "where", "frame", "time_system", "satellite"}``.

    Raises:
        MeasurementFileError: a malformed line, an unknown frame or time system, the
            satellite not in the file (or none chosen among several), no ``EOF``.
    """
    lines = text.splitlines()
    if not lines or lines[0][:2] not in ("#c", "#d"):
        raise MeasurementFileError(f"{path}: line 1: expected an SP3-c or SP3-d header ('#c' or '#d')")
    frame = canonical_frame(_field(lines[0], 47, 51), f"{path}: line 1: coordinate system (columns 47-51)")
    ids: list[str] = []
    ids_line = None
    time_system = None
    base_mm = None
    epoch = None
    epochs, rows, sig, where = [], [], [], []
    seen_eof = False
    for lineno, line in enumerate(lines, start=1):
        here = f"{path}: line {lineno}"
        if seen_eof and line.strip():
            raise MeasurementFileError(f"{here}: text after EOF")
        tag = line[:2]
        if tag == "+ ":
            ids_line = ids_line or lineno
            ids += [s for s in (line[9 + 3 * k:12 + 3 * k].strip() for k in range(17)) if s and s != "0"]
        elif tag == "%c" and time_system is None:
            ts = _field(line, 10, 12)
            ts = {"ccc": "GPS", "GAL": "GST", "QZS": "GPS", "IRN": "GPS"}.get(ts, ts)
            time_system = canonical_time_system(ts, f"{here}: time system (columns 10-12)")
        elif tag == "%f" and base_mm is None:
            base_mm = _number(line, 4, 13, here, "the position sigma base")
        elif line.startswith("*"):
            if time_system is None:
                raise MeasurementFileError(f"{here}: epoch record before the '%c' line with the time system")
            epoch = _epoch(line, here, time_system)
        elif line.startswith("P") and line[1:4].strip() == (satellite or (ids[0] if len(ids) == 1 else None)):
            if epoch is None:
                raise MeasurementFileError(f"{here}: position record before the first epoch ('*') line")
            xyz = [_number(line, a, b, here, f"{c} in km") for c, (a, b) in zip("xyz", ((5, 18), (19, 32), (33, 46)))]
            if xyz == [0.0, 0.0, 0.0]:
                raise MeasurementFileError(f"{here}: position 0, 0, 0 marks a bad or absent value; remove the record")
            exps = [_field(line, a, b) for a, b in ((62, 63), (65, 66), (68, 69))]
            if all(exps) and base_mm:
                sig.append([base_mm ** int(e) / 1000.0 for e in exps])
            else:
                sig.append([np.nan] * 3)
            epochs.append(epoch)
            rows.append([v * KM_TO_M for v in xyz])
            where.append(f"line {lineno}")
        elif line.strip() == "EOF":
            seen_eof = True
    if not ids:
        raise MeasurementFileError(f"{path}: no satellite list ('+' lines) in the header")
    if satellite is None and len(ids) > 1:
        raise MeasurementFileError(f"{path}: line {ids_line}: {len(ids)} satellites ({', '.join(ids)}); choose one "
                                   "with --satellite")
    sat = satellite or ids[0]
    if sat not in ids:
        raise MeasurementFileError(f"{path}: line {ids_line}: satellite {sat} is not in the file (it lists "
                                   f"{', '.join(ids)})")
    if not seen_eof:
        raise MeasurementFileError(f"{path}: line {len(lines)}: no 'EOF' line (truncated file?)")
    return {"epochs": epochs, "positions_m": np.asarray(rows, dtype=float).reshape(-1, 3),
            "sigma_m": np.asarray(sig, dtype=float).reshape(-1, 3), "where": where, "frame": frame,
            "time_system": time_system, "satellite": sat}
