"""The one entry for measurement files: detect the format, convert once into the model's frame
and time axis (GCRF, seconds since the scenario epoch), attach the per-fix covariance, check.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from oed.measurements.conversion import (
    FRAMES,
    canonical_frame,
    canonical_time_system,
    parse_epoch,
    resolve_declaration,
    seconds_since,
    to_gcrf,
)
from oed.measurements.core import (
    MIN_ROWS,
    MeasuredPositions,
    MeasurementFileError,
    check_covariances,
    validate_rows,
)
from oed.measurements.csv_files import read_csv
from oed.measurements.oem import looks_like_oem, read_oem
from oed.measurements.sp3 import looks_like_sp3, read_sp3

if TYPE_CHECKING:  # pragma: no cover
    from oed.scenario import Scenario

__all__ = ["read_measurements"]


def _diagonal(sigma_m: np.ndarray) -> np.ndarray:
    """``(m, 3, 3)`` covariances from per-axis sigmas (NaN rows stay NaN)."""
    C = np.zeros((sigma_m.shape[0], 3, 3))
    i = np.arange(3)
    C[:, i, i] = sigma_m**2
    C[np.any(np.isnan(sigma_m), axis=1)] = np.nan
    return C


def _csv(path: Path, text: str, ref, frame: str | None, time_system: str | None):
    d = read_csv(path, text)
    fr = resolve_declaration("frame", d["frame"], d["frame_where"], frame)
    ts = resolve_declaration("time system", d["time_system"], d["time_system_where"], time_system)
    where = d["where"]
    if d["time_column"] == "epoch":
        if fr is None:
            raise MeasurementFileError(f"{path}: no frame: declare it in the file ('# frame = ITRF') or with --frame "
                                       f"({', '.join(FRAMES)})")
        epochs = [parse_epoch(e, ts, f"{path}: {w}") for e, w in zip(d["epochs"], where)]
        if ref is None and epochs:
            ref = epochs[0]
        times = seconds_since(epochs, ref) if epochs else np.zeros(0)
    else:
        fr = fr or "GCRF"
        times = np.asarray(d["times"], dtype=float)
        if fr != "GCRF" and ref is None:
            raise MeasurementFileError(f"{path}: positions in {fr} with time_s need the scenario epoch to be "
                                       "rotated; give the scenario (or write an 'epoch' column)")
        epochs = [ref + float(t) for t in times] if fr != "GCRF" else [None] * times.size
    cov = _diagonal(d["sigma_m"])
    pos, cov = to_gcrf(fr, epochs, d["positions_m"], cov)
    return times, pos, cov, where, where, fr, ts


def read_measurements(path: str | Path, scenario: Scenario | None = None, *, frame: str | None = None,
                      time_system: str | None = None, satellite: str | None = None,
                      min_rows: int = MIN_ROWS) -> MeasuredPositions:
    """Read position measurements from a CSV, a CCSDS OEM or an SP3-c/d file.

    Args:
        path: the file; the format is detected from the content (``CCSDS_OEM_VERS`` / XML /
            JSON: OEM, ``#c`` / ``#d``: SP3, anything else: CSV, :mod:`oed.measurements.csv_files`).
        scenario: when given, the times count from ``scenario.orbit.epoch`` and must lie in
            the maneuver ``[0, T]`` (s); without, from the first fix.
        frame, time_system: the frame (:data:`oed.measurements.conversion.FRAMES`) and time
            system (:data:`oed.measurements.conversion.TIME_SYSTEMS`: ``UTC``, ``GPS``, ``TAI``,
            ``TT``, ...) when the file does not declare them
            (``--frame``, ``--time-system``); a file declaring another one is an error.
        satellite: the SP3 satellite id (needed when the file holds several).
        min_rows: fewest measurements accepted (default 2).

    Returns:
        :class:`MeasuredPositions`: ``times_s`` (m,) s since the epoch, ``positions_m`` (m, 3)
        GCRF m, ``covariance_m2`` (m, 3, 3) GCRF m^2 (NaN for fixes without) or ``None``.

    Raises:
        FileNotFoundError: no such file.
        MeasurementFileError: (a ValueError) naming the file and the line: a bad header or
            row, an unknown frame or time system, a missing or conflicting declaration, an
            SP3 without the satellite, a covariance that is not positive definite.

    Example:
        >>> m = read_measurements("fixes.csv", load_scenario("seed000-example"), frame="ITRF")  # doctest: +SKIP
        >>> m.positions_m.shape  # doctest: +SKIP
        (97, 3)
    """
    from oed.frames import brahe_epoch  # lazily: frames imports casadi

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"measurement file {path}: no such file")
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise MeasurementFileError(f"{path}: not a text file (expected CSV, CCSDS OEM or SP3)") from None
    fr = None if frame is None else canonical_frame(frame, "--frame")
    ts = None if time_system is None else canonical_time_system(time_system, "--time-system")
    ref = None if scenario is None else brahe_epoch(scenario.orbit.epoch)
    if looks_like_oem(text) or looks_like_sp3(text):
        if looks_like_oem(text):
            d = read_oem(path, text, frame=fr, time_system=ts)
        else:
            d = read_sp3(path, text, satellite)
            d["frame"] = resolve_declaration("frame", d["frame"], f"{path}: line 1", fr)
            d["time_system"] = resolve_declaration("time system", d["time_system"], str(path), ts)
            pos, cov = to_gcrf(d["frame"], d["epochs"], d["positions_m"], _diagonal(d["sigma_m"]))
            d.update(positions_m=pos, covariance_m2=cov, covariance_where=d["where"])
        if ref is None and d["epochs"]:
            ref = d["epochs"][0]
        times = seconds_since(d["epochs"], ref) if d["epochs"] else np.zeros(0)
        pos, cov, where, cov_where = d["positions_m"], d["covariance_m2"], d["where"], d["covariance_where"]
        fr, ts = d["frame"], d["time_system"]
    else:
        times, pos, cov, where, cov_where, fr, ts = _csv(path, text, ref, fr, ts)
    validate_rows(times, pos, where, str(path), scenario, min_rows)
    if cov is not None:
        check_covariances(cov, cov_where, str(path), MeasurementFileError)
        if np.all(np.isnan(cov)):
            cov = None
    epoch = scenario.orbit.epoch if scenario is not None else (None if ref is None else ref.to_pydatetime())
    return MeasuredPositions(times, pos, str(path), epoch, cov, tuple(where), fr or "GCRF", ts)
