"""Modelling-error series along an orbit sampled with brahe, the data of the Gaussian-process
calibration (:mod:`inference.workflows.calibrate`, statistics in :mod:`inference.noise.calibration`).

:func:`gravity_error_series`: seed 000 calibrates its Gaussian process on the
gravity-truncation error alone (Section 5, Fig. 1): along the orbit propagated with the
degree-70 JGM-3 field, the acceleration of the inference model's truncated field (degree
N, default 30) minus degree 70's, ``brahe.accel_gravity_spherical_harmonics``, projected on
radial, along-track (h_hat x r_hat, Eq. 11 of seed 000) and cross-track.

:func:`model_error_series`: the whole modelling error.  The truth (:mod:`inference.truth.simulate`, brahe) also has the Sun's and the Moon's attraction,
solar radiation pressure with eclipses and NRLMSISE-00 drag, which varies around the orbit,
while the model has a drag of fitted magnitude and a fixed density shape.  This module evaluates,
along a brahe trajectory of the scenario's orbit with the truth's force model, each of
those differences with brahe's own acceleration functions, in radial / along-track /
cross-track (Eq. 11 of seed 000):

* ``gravity``: degree-``reference`` minus degree-``degree`` spherical harmonics;
* ``sun``, ``moon``: third-body accelerations (low-precision ephemerides), when the truth
  has them;
* ``srp``: cannonball SRP (``cr``, ``srp_area_m2``, conical eclipse), when the truth has it;
* ``drag``: NRLMSISE-00 drag minus the model's ``a_d (rho / rho_ref) (-v_rel / |v_rel|)``
  (:mod:`inference.dynamics.atmosphere`; ``rho / rho_ref = 1`` for ``drag_density =
  "constant"``) with ``a_d`` the along-track arc mean (what the estimated drag absorbs).

The thrust is not a modelling error (both sides have it) and is left out.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from inference.dynamics.atmosphere import density_ratio, drag_shape, set_space_weather
from inference.noise.calibration import ErrorSeries
from inference.truth.forces import (
    ForceToggles,
    force_model_config,
    spacecraft_parameters,
)
from inference.truth.thrust import propagate_piecewise
from oed.constants import OMEGA_EARTH_RAD_S, UM_S2
from oed.frames import brahe_epoch, inertial_to_rsw, initial_state_eci

if TYPE_CHECKING:  # pragma: no cover
    from oed.scenario import Scenario

__all__ = ["COMPONENTS", "ModelErrorSeries", "model_error_series", "gravity_error_series", "brahe_orbit_samples"]

COMPONENTS = ("gravity", "sun", "moon", "srp", "drag")
SRP_PRESSURE_N_M2 = 4.56e-6  # solar radiation pressure at 1 AU (brahe's P_SUN)


@dataclass
class ModelErrorSeries:
    """Per-component acceleration error (truth minus model) along an orbit.

    Attributes:
        times_s: (m,) s since the epoch, uniform.
        components_rsw_um_s2: name -> (m, 3) radial / along-track / cross-track, um/s^2.
        degree, reference_degree: model and truth gravity degree.
        mean_drag_um_s2: the drag magnitude a_d the model would fit (subtracted from ``drag``).
    """

    times_s: np.ndarray
    components_rsw_um_s2: dict
    degree: int
    reference_degree: int
    mean_drag_um_s2: float

    @property
    def total_rsw_um_s2(self) -> np.ndarray:
        return sum(self.components_rsw_um_s2.values())

    def summary(self) -> dict:
        """Per component and axis: mean and standard deviation, um/s^2."""
        return {k: {"mean_um_s2": v.mean(0).tolist(), "std_um_s2": v.std(0).tolist()}
                for k, v in self.components_rsw_um_s2.items()}


def brahe_orbit_samples(scenario: "Scenario", force_config, params, hours: float, step_s: float,
                        progress: bool = False, desc: str = "orbit"):
    """Propagate the scenario's orbit with brahe under ``force_config`` and sample it.

    Returns:
        ``(epoch, times_s (m,), states (m, 6) GCRF m and m/s, rotations (m, 3, 3) GCRF to
        ITRF)`` on ``0, step_s, ... <= hours``.
    """
    import brahe as bh

    epoch = brahe_epoch(scenario.orbit.epoch)
    x0 = initial_state_eci(scenario.orbit)
    T = hours * 3600.0
    trajectory = propagate_piecewise(epoch, x0, force_config, params, [T])  # no thrust: one propagator
    times = np.minimum(np.arange(0.0, T + 1e-9, step_s), T)  # the last sample inside the propagated arc
    X = np.empty((times.size, 6))
    R = np.empty((times.size, 3, 3))
    it = range(times.size)
    if progress:
        from tqdm import tqdm

        it = tqdm(it, desc=desc, unit="pt")
    for i in it:
        e = epoch + float(times[i])
        X[i] = trajectory.state(times[i])
        R[i] = bh.rotation_eci_to_ecef(e)
    return epoch, times, X, R


def model_error_series(scenario: "Scenario", *, degree: int | None = None, reference_degree: int | None = None,
                       hours: float = 16.0, step_s: float = 5.0, progress: bool = False) -> ModelErrorSeries:
    """Evaluate the truth-minus-model accelerations along the scenario's orbit.

    Args:
        scenario: orbit, epoch, spacecraft and the ``[truth]`` force model.
        degree: the model's gravity degree (default ``inference.dynamics.gravity_degree``).
        reference_degree: the truth's (default ``truth.gravity_degree``).
        hours: arc length, h.
        step_s: sampling interval, s.
        progress: tqdm bar over the samples.

    Returns:
        :class:`ModelErrorSeries`.
    """
    import brahe as bh

    degree = scenario.inference.gravity_degree if degree is None else int(degree)
    reference_degree = scenario.truth.gravity_degree if reference_degree is None else int(reference_degree)
    params = _prepare(scenario, degree, reference_degree, hours, step_s)
    tr, sc = scenario.truth, scenario.spacecraft
    forces = ForceToggles.from_scenario(scenario)
    epoch, times, X, Rot = brahe_orbit_samples(scenario, force_model_config(forces, params), params, hours, step_s,
                                               progress, "model error")
    names = ["gravity"] + [b for b in ("sun", "moon") if b in tr.third_body] + (["srp"] if tr.srp else []) + (
        ["drag"] if tr.drag else [])
    acc = {k: np.zeros((times.size, 3)) for k in names}
    acc["gravity"] = _gravity_difference(X, Rot, reference_degree, degree)
    for i, (x, R) in enumerate(zip(X, Rot)):
        e = epoch + float(times[i])
        if "sun" in acc:
            acc["sun"][i] = bh.accel_third_body_sun(e, x[:3])
        if "moon" in acc:
            acc["moon"][i] = bh.accel_third_body_moon(e, x[:3])
        if "srp" in acc:
            r_sun = bh.sun_position(e)
            acc["srp"][i] = (np.asarray(bh.accel_solar_radiation_pressure(x[:3], r_sun, sc.mass_kg, sc.cr,
                                                                          sc.srp_area_m2, SRP_PRESSURE_N_M2))
                             * bh.eclipse_conical(x[:3], r_sun))
        if "drag" in acc:
            rho = bh.density_nrlmsise00(e, R @ x[:3])
            acc["drag"][i] = bh.accel_drag(x, rho, sc.mass_kg, sc.drag_area_m2, sc.cd, R)
    mean_drag = 0.0
    if "drag" in acc:
        omega = np.array([0.0, 0.0, OMEGA_EARTH_RAD_S])
        v_rel = X[:, 3:] - np.cross(omega, X[:, :3])
        u = -v_rel / np.linalg.norm(v_rel, axis=1)[:, None]
        # the model's drag a_d rho(r)/rho_ref u with a_d what the fit estimates: the along-
        # track position follows the arc mean of the along-track drag, so a_d matches that
        # mean and the error left has none (a least-squares a_d, weighted by the ratio,
        # left -0.08 um/s^2 of mean at 350 km SSO: a constant the estimated drag absorbs,
        # which the kernel's slow band then counted as error)
        ratio = density_ratio(X[:, :3], [0.0, 0.0, 1.0], drag_shape(scenario, max(float(times[-1]), 1.0)), times,
                              X[:, 3:])
        mean_drag = float(np.sum(np.sum(acc["drag"] * u, axis=1)) / np.sum(ratio))
        acc["drag"] = acc["drag"] - mean_drag * ratio[:, None] * u
    rsw = {k: inertial_to_rsw(X[:, :3], X[:, 3:], v) / UM_S2 for k, v in acc.items()}
    return ModelErrorSeries(times, rsw, degree, reference_degree, mean_drag / UM_S2)


def gravity_error_series(
    scenario: "Scenario",
    *,
    degree: int = 30,
    reference_degree: int = 70,
    hours: float = 6.0,
    step_s: float = 5.0,
    progress: bool = False,
) -> ErrorSeries:
    """Acceleration error of the degree-``degree`` field against ``reference_degree`` along
    the scenario orbit propagated with the reference field (seed 000, Section 5, Fig. 1).

    Args:
        scenario: gives the initial orbit and epoch.
        degree: truncated (inference-model) degree and order.
        reference_degree: reference degree and order (<= 70, JGM-3).
        hours: arc length, h.
        step_s: sampling interval, s.
        progress: show a tqdm bar over the samples.

    Returns:
        :class:`inference.noise.calibration.ErrorSeries` (error = a_degree -
        a_reference, um/s^2, RSW).
    """
    import brahe as bh

    params = _prepare(scenario, degree, reference_degree, hours, step_s)
    fc = bh.ForceModelConfig(
        gravity=bh.GravityConfiguration(degree=reference_degree, order=reference_degree, model_type=bh.GravityModelType.JGM3)
    )
    _, times, states, Rot = brahe_orbit_samples(scenario, fc, params, hours, step_s, progress, "gravity error")
    err = _gravity_difference(states, Rot, degree, reference_degree)
    rsw = inertial_to_rsw(states[:, :3], states[:, 3:], err) / UM_S2
    return ErrorSeries(times, rsw, degree, reference_degree)


def _prepare(scenario: "Scenario", degree: int, reference_degree: int, hours: float, step_s: float) -> np.ndarray:
    """Check the degrees and the arc, initialise brahe's EOP and space weather (the truth's),
    and return the spacecraft parameters ``[mass, drag area, cd, srp area, cr]`` under the
    scenario's truth toggles (:func:`inference.truth.forces.spacecraft_parameters`)."""
    if not 2 <= degree < reference_degree <= 70:
        raise ValueError(f"degree: expected 2 <= degree < reference_degree <= 70, got {degree} and {reference_degree}")
    if not (hours > 0 and step_s > 0):
        raise ValueError(f"hours and step_s: expected positive values, got {hours:g} and {step_s:g}")
    tr = scenario.truth
    set_space_weather(tr.f107, tr.f107a, tr.kp)
    return spacecraft_parameters(scenario.spacecraft, ForceToggles.from_scenario(scenario))


def _gravity_difference(states: np.ndarray, rotations: np.ndarray, degree_a: int, degree_b: int) -> np.ndarray:
    """(m, 3) JGM-3 acceleration to degree and order ``degree_a`` minus ``degree_b`` at
    ``states`` (m, 6) GCRF with the GCRF-to-ITRF ``rotations`` (m, 3, 3), m/s^2 GCRF."""
    import brahe as bh

    model = bh.GravityModel.from_model_type(bh.GravityModelType.JGM3)
    return np.array([np.asarray(bh.accel_gravity_spherical_harmonics(x[:3], R, model, degree_a, degree_a))
                     - np.asarray(bh.accel_gravity_spherical_harmonics(x[:3], R, model, degree_b, degree_b))
                     for x, R in zip(states, rotations)])
