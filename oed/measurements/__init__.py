"""Measured positions: reading and writing the files the inference consumes.

Three formats are read by :func:`read_measurements` (the format is detected from the content):

* CSV (:mod:`oed.measurements.csv_files`): the native ``time_s,x_m,y_m,z_m`` (seconds since the
  scenario epoch, GCRF), or a receiver's file with an ISO 8601 ``epoch`` column, positions in
  ITRF / GCRF / EME2000 / TEME / TOD / MOD, a declared time system (UTC, GPS, TAI, TT, ...) and optional
  per-fix sigmas ``sigma_x_m, sigma_y_m, sigma_z_m``;
* a CCSDS Orbit Ephemeris Message (KVN, XML or JSON, parsed by ``brahe.ccsds.OEM``,
  :mod:`oed.measurements.oem`) in any of those frames and time systems, its states taken as
  position measurements (velocities are ignored) and the position block of its covariance
  blocks as the per-fix covariance;
* an SP3-c/d precise-orbit file (:mod:`oed.measurements.sp3`), one satellite chosen by id.

Everything is converted once, at load time, into the model's frame and time axis (GCRF,
seconds since the scenario epoch) with brahe's frame transformations and time systems
(:mod:`oed.measurements.conversion`); per-fix covariances are rotated with the positions.
These are the observations lambda* of Eq. 3 of seed 000.  Every bad input raises
:class:`MeasurementFileError` (a ``ValueError``) naming the file and, where there is one, the
line: non-numeric or NaN values, a wrong header, unsorted or duplicate times, positions that
look like kilometres, times outside the maneuver ``[0, T]``, too few rows, an unknown frame or
time system, a declaration missing or contradicting the caller's, an SP3 file without the
satellite, a covariance that is not positive definite.  Nothing is silently dropped.

Example:
    >>> m = MeasuredPositions(np.array([0.0, 600.0]), np.array([[7e6, 0, 0], [0, 7e6, 0.0]]))
    >>> m.measurement_vector().tolist()
    [7000000.0, 0.0, 0.0, 7000000.0, 0.0, 0.0]
"""

import numpy as np  # noqa: F401 - the docstring example

from oed.measurements.conversion import FRAMES, TIME_SYSTEMS
from oed.measurements.core import (
    CSV_HEADER,
    MeasuredPositions,
    MeasurementFileError,
    check_covariances,
    check_times,
    measurement_covariance,
    measurement_vector,
    vector_rows,
)
from oed.measurements.csv_files import write_measurements_csv
from oed.measurements.oem import write_measurements_oem, write_trajectory_oem
from oed.measurements.read import read_measurements

__all__ = [
    "CSV_HEADER",
    "FRAMES",
    "TIME_SYSTEMS",
    "MeasuredPositions",
    "MeasurementFileError",
    "check_covariances",
    "check_times",
    "measurement_covariance",
    "measurement_vector",
    "vector_rows",
    "read_measurements",
    "write_measurements_csv",
    "write_measurements_oem",
    "write_trajectory_oem",
]
