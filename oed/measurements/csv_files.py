"""The measurement CSV: the simulator's native file and a receiver's navigation solution.

Header (the first line that is not a comment) and columns::

    time_s | epoch , x_m , y_m , z_m [, sigma_x_m , sigma_y_m , sigma_z_m]

* ``time_s``: SI seconds since the scenario epoch; ``epoch``: an ISO 8601 date-time
  (``2022-01-01T00:10:18.000``; a trailing ``Z`` means UTC) in the declared time system.
* ``x_m, y_m, z_m``: the position in the declared frame, metres.
* ``sigma_x_m, sigma_y_m, sigma_z_m`` (optional): the fix's 1-sigma per axis of that frame,
  metres; a row may leave all three empty, and that fix then uses the scenario's
  ``measurements.sigma_m``.

Declarations in comment lines, ``# frame = ITRF`` and ``# time_system = GPS``
(:mod:`oed.measurements.conversion`), or from the caller (``--frame``, ``--time-system``);
the file's wins and a disagreement is an error.  Without a declaration a ``time_s`` file is
the native GCRF one; an ``epoch`` file must name its frame and time system.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from oed.measurements.conversion import canonical_frame, canonical_time_system
from oed.measurements.core import CSV_HEADER, MeasurementFileError, check_arrays

__all__ = ["read_csv", "write_measurements_csv"]

SIGMA_COLUMNS = ("sigma_x_m", "sigma_y_m", "sigma_z_m")
_DECLARATION = re.compile(r"^#\s*(frame|time_system)\s*[=:]\s*(\S+)\s*$", re.IGNORECASE)


def _header(path: Path, lineno: int, line: str) -> tuple[str, bool]:
    cols = tuple(f.strip() for f in line.split(","))
    ok = (len(cols) in (4, 7) and cols[0] in ("time_s", "epoch") and cols[1:4] == CSV_HEADER[1:]
          and (len(cols) == 4 or cols[4:] == SIGMA_COLUMNS))
    if not ok:
        raise MeasurementFileError(
            f"{path}: line {lineno}: expected the header '{','.join(CSV_HEADER)}' (or 'epoch' for 'time_s', and "
            f"optionally ',{','.join(SIGMA_COLUMNS)}'), got {line!r}")
    return cols[0], len(cols) == 7


def _sigmas(path: Path, lineno: int, fields: list[str], line: str) -> list[float]:
    if all(f == "" for f in fields):
        return [np.nan] * 3
    try:
        s = [float(f) for f in fields]
    except ValueError:
        raise MeasurementFileError(f"{path}: line {lineno}: sigma_x_m, sigma_y_m, sigma_z_m must be three numbers "
                                   f"or all empty, got {line!r}") from None
    if not all(np.isfinite(v) and v > 0 for v in s):
        raise MeasurementFileError(f"{path}: line {lineno}: sigmas must be positive finite metres, got "
                                   + ", ".join(f"{v:g}" for v in s))
    return s


def read_csv(path: Path, text: str) -> dict:
    """Parse a measurement CSV (no conversion yet).

    Returns:
        ``{"time_column", "times" (floats, s) or "epochs" (strings), "positions_m" (m, 3),
        "sigma_m" (m, 3) (NaN where none), "where", "frame" / "time_system" (declared or
        ``None``) and "frame_where" / "time_system_where"}``.

    Raises:
        MeasurementFileError: naming the file and the line.
    """
    decl: dict[str, tuple[str, str]] = {}
    column, has_sigma = None, False
    stamps, rows, sig, where = [], [], [], []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            d = _DECLARATION.match(line)
            if d:
                key = d.group(1).lower()
                here = f"{path}: line {lineno}"
                value = (canonical_frame if key == "frame" else canonical_time_system)(d.group(2), here)
                if key in decl and decl[key][0] != value:
                    raise MeasurementFileError(f"{here}: {key} {value} contradicts {decl[key][0]} declared at "
                                               f"{decl[key][1]}")
                decl[key] = (value, here)
            continue
        if column is None:
            column, has_sigma = _header(path, lineno, line)
            continue
        fields = [f.strip() for f in line.split(",")]
        n = 7 if has_sigma else 4
        if len(fields) != n:
            raise MeasurementFileError(f"{path}: line {lineno}: expected {n} comma-separated values, "
                                       f"got {len(fields)}: {line!r}")
        try:
            vals = [float(f) for f in fields[1 if column == "epoch" else 0:4]]
        except ValueError:
            raise MeasurementFileError(f"{path}: line {lineno}: non-numeric value in {line!r}") from None
        stamps.append(fields[0] if column == "epoch" else vals[0])
        rows.append(vals[-3:])
        sig.append(_sigmas(path, lineno, fields[4:], line) if has_sigma else [np.nan] * 3)
        where.append(f"line {lineno}")
    if column is None:
        raise MeasurementFileError(f"{path}: empty file; expected the header '{','.join(CSV_HEADER)}'")
    frame, time_system = decl.get("frame", (None, None)), decl.get("time_system", (None, None))
    return {"time_column": column, ("epochs" if column == "epoch" else "times"): stamps,
            "positions_m": np.asarray(rows, dtype=float).reshape(-1, 3), "sigma_m": np.asarray(sig).reshape(-1, 3),
            "where": where, "frame": frame[0], "frame_where": frame[1] or str(path),
            "time_system": time_system[0], "time_system_where": time_system[1] or str(path)}


def write_measurements_csv(path: str | Path, times_s, positions_m, *, sigma_m=None, epochs=None,
                           frame: str | None = None, time_system: str | None = None) -> Path:
    """Write measurements as CSV: the native ``time_s,x_m,y_m,z_m`` (GCRF, seconds since the
    epoch) or, with ``epochs`` / ``frame`` / ``time_system`` / ``sigma_m``, a receiver-style
    file with its declarations.

    Args:
        path: output file.
        times_s: (m,) seconds since the scenario epoch (ignored for the column when ``epochs``).
        positions_m: (m, 3) positions in ``frame``, metres.
        sigma_m: optional (m, 3) per-axis sigmas, m (NaN rows are written empty).
        epochs: optional (m,) ISO 8601 strings written as the ``epoch`` column.
        frame, time_system: written as ``# frame = ...`` / ``# time_system = ...`` when given.

    Returns:
        The path written.  Values are written with 17 significant digits (round-trip exact).
    """
    t, p = check_arrays(times_s, positions_m)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [f"# {k} = {v}" for k, v in (("frame", frame), ("time_system", time_system)) if v is not None]
    cols = ("epoch",) + CSV_HEADER[1:] if epochs is not None else CSV_HEADER
    lines.append(",".join(cols + (SIGMA_COLUMNS if sigma_m is not None else ())))
    stamps = list(epochs) if epochs is not None else [repr(x) for x in t.tolist()]
    sig = None if sigma_m is None else np.asarray(sigma_m, dtype=float).reshape(p.shape)
    for i, (x, y, z) in enumerate(p.tolist()):
        row = f"{stamps[i]},{x!r},{y!r},{z!r}"
        if sig is not None:
            row += ",,," if np.any(np.isnan(sig[i])) else "," + ",".join(repr(float(v)) for v in sig[i])
        lines.append(row)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(path)
    return path
