"""The observations every estimation method fits: measured positions checked against the
scenario and arranged as seed 000's measurement vector (Eq. 3: all x, then all y, then all z).

A data set is rejected when it cannot belong to the scenario: times that
:func:`oed.measurements.check_times` refuses (fewer than 2, not increasing, outside the
maneuver ``[0, T]``), positions that are not ``(m, 3)`` finite numbers, or positions that
the data gate :func:`inference.estimation.consistency.check_orbit_consistency` does not
place on the scenario's orbit at the scenario's epoch (it names the likely cause: minutes
for seconds, km for m, an epoch offset, another spacecraft).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from inference.estimation.consistency import check_orbit_consistency
from oed.measurements import check_times, measurement_vector
from oed.scenario import Scenario

__all__ = ["Observations", "check_measurements", "observations"]


@dataclass(frozen=True)
class Observations:
    """Checked measurements of one scenario.

    Attributes:
        times_s: ``(m,)`` measurement times, s since the epoch.
        positions_m: ``(m, 3)`` measured GCRF positions, m.
        vector_m: ``(3m,)`` the observed measurement vector ``lambda*`` of seed 000 Eq. 3, m.
        sigma_m: 1-sigma measurement noise per axis (``scenario.measurements.sigma_m``), m.
        source: where the data came from (file name or description).
    """

    times_s: np.ndarray
    positions_m: np.ndarray
    vector_m: np.ndarray
    sigma_m: float
    source: str

    @property
    def count(self) -> int:
        """Number of measurement times m."""
        return int(self.times_s.size)


def check_measurements(scenario: Scenario, times_s, positions_m, source: str = "measurements") -> dict:
    """Reject measurements that cannot belong to ``scenario``.

    Args:
        scenario: the scenario the data should belong to.
        times_s: ``(m,)`` measurement times, s since the epoch.
        positions_m: ``(m, 3)`` GCRF positions, m.
        source: name of the data in error messages.

    Returns:
        What the data gate measured (:func:`check_orbit_consistency`).

    Raises:
        ValueError: naming ``source`` and what was expected
            (:class:`inference.estimation.consistency.InconsistentMeasurements` for data
            off the scenario's orbit or epoch).
    """
    t = check_times(times_s, source, min_count=2, duration_s=scenario.maneuver.duration_s)
    r = np.asarray(positions_m, dtype=float)
    if r.shape != (t.size, 3):
        raise ValueError(f"{source}: expected positions of shape ({t.size}, 3) for {t.size} times, got {r.shape}")
    if not np.all(np.isfinite(r)):
        raise ValueError(f"{source}: NaN or infinite positions")
    return check_orbit_consistency(scenario, t, r, source)


def observations(scenario: Scenario, measurements) -> Observations:
    """Check ``measurements`` against ``scenario`` (:func:`check_measurements`) and arrange them.

    Args:
        scenario: the scenario (supplies the maneuver, the orbit and ``measurements.sigma_m``).
        measurements: object with ``times_s`` (m,) s since the epoch and ``positions_m``
            (m, 3) GCRF m, optionally ``source`` (:class:`oed.measurements.MeasuredPositions`).

    Returns:
        :class:`Observations`.
    """
    source = str(getattr(measurements, "source", "") or "measurements")
    times = np.asarray(measurements.times_s, dtype=float).reshape(-1)
    pos = np.asarray(measurements.positions_m, dtype=float)
    check_measurements(scenario, times, pos, source)
    return Observations(times, pos, measurement_vector(pos), float(scenario.measurements.sigma_m), source)
