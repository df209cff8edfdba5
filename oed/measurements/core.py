"""The measurement model's data types and checks: measured positions (seed 000 Eq. 3), the
one measurement-time validator and the per-fix measurement covariance.

:class:`MeasuredPositions` holds what every reader of :mod:`oed.measurements` returns, already
in the model's frame and time axis: seconds since the scenario epoch, GCRF positions and, per
fix, an optional 3x3 GCRF covariance.  :func:`check_times` is the one validator of
measurement times, used for these files, for the scenario's ``measurements.times_s``, for
schedule files and for the truth simulator.  :func:`measurement_covariance` arranges per-fix
covariances as the block-diagonal ``R`` of the measurement vector (Eq. 3 order).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from oed.scenario import Scenario

__all__ = [
    "CSV_HEADER",
    "MeasuredPositions",
    "MeasurementFileError",
    "check_covariances",
    "check_times",
    "measurement_covariance",
    "measurement_vector",
    "vector_rows",
]

CSV_HEADER = ("time_s", "x_m", "y_m", "z_m")
MIN_ROWS = 2  # seed 000's velocity prior needs a two-point fit
KM_LIKE_NORM_M = 1.0e5  # |r| below this is a position in km, not m (LEO..GEO in km < 5e4)
MIN_RADIUS_M = 6.0e6  # below this (and above KM_LIKE_NORM_M) the point is inside the Earth
TIME_TOLERANCE_S = 1e-6


class MeasurementFileError(ValueError):
    """A measurement file is unreadable or holds a bad row (the message names file and line)."""


@dataclass(frozen=True)
class MeasuredPositions:
    """Position measurements (Eq. 3 of seed 000) in the model's frame and time axis.

    Attributes:
        times_s: (m,) measurement times, seconds since the scenario epoch (or, read without a
            scenario, since the first fix), strictly increasing.
        positions_m: (m, 3) GCRF positions, metres.
        source: where they came from (file path or a description).
        epoch: the UTC epoch the times count from, if known.
        covariance_m2: (m, 3, 3) per-fix GCRF position covariance, m^2, NaN for a fix that
            carries none (the scenario's ``measurements.sigma_m`` then applies); ``None`` when
            no fix carries one.
        labels: (m,) where each fix came from in ``source`` (``"line 7"``, ``"state 3"``),
            for the messages and the outlier list.
        frame, time_system: the frame and time scale the file was written in (converted
            from; ``frame`` ``"GCRF"`` and ``time_system`` ``None`` for seconds since the epoch).
    """

    times_s: np.ndarray
    positions_m: np.ndarray
    source: str = "<memory>"
    epoch: datetime | None = None
    covariance_m2: np.ndarray | None = field(default=None, repr=False)
    labels: tuple[str, ...] | None = None
    frame: str = "GCRF"
    time_system: str | None = None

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


def vector_rows(m: int, fixes, *, fix_major: bool = False) -> np.ndarray:
    """Rows of the fixes ``fixes`` in a measurement vector of ``m`` fixes in Eq. 3 order: in the
    subset's own Eq. 3 order (``[x_j.., y_j.., z_j..]``), or fix-major (``x_j, y_j, z_j`` for each
    fix in turn).

    Example:
        >>> vector_rows(3, [0, 2]).tolist(), vector_rows(3, [0, 2], fix_major=True).tolist()
        ([0, 2, 3, 5, 6, 8], [0, 3, 6, 2, 5, 8])
    """
    rows = int(m) * np.arange(3)[:, None] + np.asarray(fixes, dtype=int).reshape(-1)[None, :]
    return (rows.T if fix_major else rows).reshape(-1)


def measurement_covariance(covariance_m2, sigma_m: float) -> np.ndarray:
    """The measurement-noise covariance ``R`` of the vector of seed 000 Eq. 3 from per-fix
    covariances: fix ``i``'s 3x3 block sits at rows and columns ``axis * m + i``.

    Args:
        covariance_m2: ``(m, 3, 3)`` per-fix covariances, m^2, NaN for a fix without one.
        sigma_m: the per-axis sigma of a fix without its own covariance, m (> 0).

    Returns:
        ``(3m, 3m)`` block-diagonal (in time) covariance, m^2.

    Example:
        >>> R = measurement_covariance(np.array([np.diag([1.0, 4.0, 9.0]), np.full((3, 3), np.nan)]), 2.0)
        >>> np.diag(R).tolist()
        [1.0, 4.0, 4.0, 4.0, 9.0, 4.0]
    """
    if not sigma_m > 0:
        raise ValueError(f"sigma_m: expected a positive sigma in m, got {sigma_m!r}")
    C = np.asarray(covariance_m2, dtype=float)
    m = C.shape[0]
    blocks = np.where(np.isnan(C), np.eye(3) * float(sigma_m) ** 2, C)
    R = np.zeros((3, m, 3, m))
    i = np.arange(m)
    R[:, i, :, i] = blocks
    return R.reshape(3 * m, 3 * m)


def check_covariances(covariance_m2, where, source: str, error: type = ValueError) -> None:
    """Every per-fix covariance symmetric and positive definite (NaN blocks: none given).

    Args:
        covariance_m2: ``(m, 3, 3)`` covariances, m^2.
        where: ``(m,)`` labels of the fixes for the messages (``"line 7"``).
        source: the file's name for the messages.
        error: the exception class raised.

    Raises:
        ``error``: naming ``source`` and the fix's label, with the smallest eigenvalue.
    """
    C = np.asarray(covariance_m2, dtype=float)
    for i, c in enumerate(C):
        if np.all(np.isnan(c)):
            continue
        if not np.all(np.isfinite(c)):
            raise error(f"{source}: {where[i]}: covariance with NaN or infinite entries")
        if not np.allclose(c, c.T, rtol=0.0, atol=1e-9 * np.max(np.abs(c))):
            raise error(f"{source}: {where[i]}: covariance is not symmetric")
        try:
            np.linalg.cholesky(c)
        except np.linalg.LinAlgError:
            raise error(f"{source}: {where[i]}: covariance is not positive definite (smallest eigenvalue "
                        f"{np.linalg.eigvalsh(c)[0]:g} m^2)") from None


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


def validate_rows(
    times_s: np.ndarray,
    positions_m: np.ndarray,
    where: list[str],
    source: str,
    scenario: Scenario | None,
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


def check_arrays(times_s, positions_m) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(times_s, dtype=float).reshape(-1)
    p = np.asarray(positions_m, dtype=float)
    if p.shape != (t.size, 3):
        raise ValueError(f"positions_m: expected shape ({t.size}, 3) to match times_s, got {p.shape}")
    return t, p


