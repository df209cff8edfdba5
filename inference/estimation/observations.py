"""The observations every estimation method fits: measured positions checked against the
scenario and arranged as seed 000's measurement vector (Eq. 3: all x, then all y, then all z),
with their measurement-noise covariance ``R``.

**Per-fix noise.**  Fix ``i`` has the 3x3 GCRF covariance ``R_i`` its file gave
(:attr:`oed.measurements.MeasuredPositions.covariance_m2`: CSV sigmas or OEM covariance
blocks, rotated at load time) or, without one, ``sigma_m^2 I`` with the scenario's
``measurements.sigma_m``.  ``R`` is block diagonal in time (:func:`oed.measurements.measurement_covariance`);
every method takes it from here: the ensemble methods work in the whitened space
``w = L^-1 v`` (``R_i = L_i L_i^T``), where the noise is ``N(0, I)`` and the Kalman update of
seed 000 Eqs. 7-8 with ``sigma = 1`` is the update with ``R``; the Gauss-Newton fits and the
diagnosis put ``R`` (plus the modelling error) under their Cholesky factor.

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
from oed.measurements import (
    check_covariances,
    check_times,
    measurement_covariance,
    measurement_vector,
)
from oed.scenario import Scenario

__all__ = ["Observations", "check_measurements", "observations"]


@dataclass(frozen=True)
class Observations:
    """Checked measurements of one scenario.

    Attributes:
        times_s: ``(m,)`` measurement times, s since the epoch.
        positions_m: ``(m, 3)`` measured GCRF positions, m.
        vector_m: ``(3m,)`` the observed measurement vector ``lambda*`` of seed 000 Eq. 3, m.
        sigma_m: 1-sigma measurement noise per axis of a fix without its own covariance
            (``scenario.measurements.sigma_m``), m.
        source: where the data came from (file name or description).
        covariance_m2: ``(m, 3, 3)`` per-fix GCRF noise covariances ``R_i`` (every fix filled), m^2.
        labels: ``(m,)`` where each fix came from (``"line 7"``), for the outlier list.
        own_covariance: ``(m,)`` whether fix i's covariance came with the data.
    """

    times_s: np.ndarray
    positions_m: np.ndarray
    vector_m: np.ndarray
    sigma_m: float
    source: str
    covariance_m2: np.ndarray
    labels: tuple[str, ...]
    own_covariance: np.ndarray

    @property
    def count(self) -> int:
        """Number of measurement times m."""
        return int(self.times_s.size)

    @property
    def metric(self) -> str:
        """How ``R`` was made, for the fit statistics' ``metric``."""
        own = int(np.sum(self.own_covariance))
        return "sigma^2 I" if own == 0 else f"per-fix R ({own} of {self.count} fixes their own, others sigma^2 I)"

    def noise_covariance(self) -> np.ndarray:
        """``R``: ``(3m, 3m)`` measurement-noise covariance in Eq. 3 order, m^2."""
        return measurement_covariance(self.covariance_m2, self.sigma_m)

    def _inverse_factors(self) -> np.ndarray:
        """``(m, 3, 3)`` ``L_i^-1`` (computed once)."""
        if getattr(self, "_linv", None) is None:
            object.__setattr__(self, "_linv", np.linalg.inv(np.linalg.cholesky(self.covariance_m2)))
        return self._linv

    def whiten(self, vectors) -> np.ndarray:
        """``L^-1 v`` for ``(..., 3m)`` vectors in Eq. 3 order (``R_i = L_i L_i^T`` per fix).

        Returns:
            ``(..., 3m)`` whitened vectors (dimensionless), Eq. 3 order.
        """
        v = np.asarray(vectors, dtype=float)
        m = self.count
        x = np.swapaxes(v.reshape(*v.shape[:-1], 3, m), -1, -2)  # (..., m, 3)
        w = np.einsum("mij,...mj->...mi", self._inverse_factors(), x)
        return np.swapaxes(w, -1, -2).reshape(v.shape)

    def subset(self, keep) -> Observations:
        """The observations of the fixes at the indices ``keep`` (after outliers are removed)."""
        k = np.asarray(keep, dtype=int)
        pos = self.positions_m[k]
        return Observations(self.times_s[k], pos, measurement_vector(pos), self.sigma_m, self.source,
                            self.covariance_m2[k], tuple(self.labels[i] for i in k), self.own_covariance[k])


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
            (m, 3) GCRF m, optionally ``source``, ``covariance_m2`` (m, 3, 3) GCRF m^2 (NaN
            for a fix without) and ``labels`` (:class:`oed.measurements.MeasuredPositions`).

    Returns:
        :class:`Observations`.
    """
    source = str(getattr(measurements, "source", "") or "measurements")
    times = np.asarray(measurements.times_s, dtype=float).reshape(-1)
    pos = np.asarray(measurements.positions_m, dtype=float)
    check_measurements(scenario, times, pos, source)
    sigma = float(scenario.measurements.sigma_m)
    labels = getattr(measurements, "labels", None) or tuple(f"fix {i + 1}" for i in range(times.size))
    cov = getattr(measurements, "covariance_m2", None)
    own = np.zeros(times.size, dtype=bool)
    if cov is not None:
        cov = np.asarray(cov, dtype=float)
        if cov.shape != (times.size, 3, 3):
            raise ValueError(f"{source}: expected covariances of shape ({times.size}, 3, 3), got {cov.shape}")
        check_covariances(cov, labels, source)
        own = ~np.all(np.isnan(cov), axis=(1, 2))
    full = np.where(own[:, None, None], np.nan_to_num(cov) if cov is not None else 0.0, np.eye(3) * sigma**2)
    return Observations(times, pos, measurement_vector(pos), sigma, source, full, tuple(labels), own)
