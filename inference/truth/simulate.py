"""The high-fidelity truth: one brahe propagation of a scenario and its noisy measurements.

This is the stand-in for the GMAT simulation of seed 000, Section 4 (the force model of
:mod:`inference.truth.forces`); it is never used by the inference itself (that uses the
low-fidelity model of Eq. 9).  Measurements are the true GCRF positions plus independent
Gaussian noise per axis (Eqs. 5-6 of seed 000).

Python API::

    truth = simulate_truth(load_scenario("seed000-example"))
    truth.measured_positions_m      # (97, 3) noisy GCRF positions, m
    truth.mean_along_track_drag_um_s2
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from datetime import datetime
from typing import TYPE_CHECKING

import numpy as np

from inference.dynamics.atmosphere import set_space_weather
from inference.truth.forces import (
    ForceToggles,
    drag_accelerations,
    force_model_config,
    spacecraft_parameters,
)
from inference.truth.thrust import propagate_piecewise, thrust_control
from oed.constants import UM_S2
from oed.frames import brahe_epoch, initial_state_eci, rsw_basis
from oed.measurements import MeasuredPositions, check_times

if TYPE_CHECKING:  # pragma: no cover
    from oed.scenario import Scenario

__all__ = ["TruthResult", "simulate_truth"]


@dataclass
class TruthResult:
    """A simulated truth trajectory and its noisy measurements.

    Attributes:
        scenario_name: the scenario's name.
        epoch: UTC epoch the times count from.
        initial_state: (6,) GCRF position (m) and velocity (m/s) at t = 0.
        times_s: (m,) measurement times, s since the epoch.
        states: (m, 6) noise-free GCRF states at the measurement times (m, m/s).
        measured_positions_m: (m, 3) positions plus noise (Eqs. 5-6 of seed 000), m.
        noise_sigma_m: per-axis 1-sigma noise, m.
        seed: seed of ``numpy.random.default_rng`` that drew the noise.
        segments_s: (k, 2) thrust-on intervals, s.
        accelerations_um_s2: (k,) thrust acceleration magnitude per segment as flown
            (after ``thrust_scale``; zeros with thrust off), um/s^2.
        forces: the :class:`ForceToggles` used.
        duration_s: the maneuver length T, s.
        dense_times_s, dense_states: a finer sampling of the trajectory (s; m, m/s).
        drag_along_track_um_s2: (n,) along-track drag deceleration at ``dense_times_s``
            (positive = opposing the along-track direction), um/s^2.
        mean_along_track_drag_um_s2: its average over [0, T] (trapezoid rule): the "true
            average atmospheric drag acceleration" of seed 000, Section 7.
        mean_drag_magnitude_um_s2: average of |a_drag| over [0, T].
        runtime_s: wall time of the propagation.
    """

    scenario_name: str
    epoch: datetime
    initial_state: np.ndarray
    times_s: np.ndarray
    states: np.ndarray
    measured_positions_m: np.ndarray
    noise_sigma_m: float
    seed: int
    segments_s: np.ndarray
    accelerations_um_s2: np.ndarray
    forces: ForceToggles
    duration_s: float
    dense_times_s: np.ndarray
    dense_states: np.ndarray
    drag_along_track_um_s2: np.ndarray
    mean_along_track_drag_um_s2: float
    mean_drag_magnitude_um_s2: float
    runtime_s: float = 0.0
    space_weather: dict = field(default_factory=dict)

    @property
    def positions_m(self) -> np.ndarray:
        """(m, 3) noise-free positions, m."""
        return self.states[:, :3]

    def measurements(self):
        """The noisy positions as :class:`oed.measurements.MeasuredPositions`."""
        return MeasuredPositions(self.times_s.copy(), self.measured_positions_m.copy(), f"truth:{self.scenario_name}", self.epoch)

    def to_json_dict(self) -> dict:
        return {
            "scenario": self.scenario_name,
            "epoch": self.epoch.strftime("%Y-%m-%dT%H:%M:%S.%fZ"),
            "frame": "GCRF",
            "initial_state": {
                "position_m": self.initial_state[:3],
                "velocity_m_s": self.initial_state[3:],
            },
            "duration_s": self.duration_s,
            "segments_s": self.segments_s,
            "true_acceleration_um_s2": self.accelerations_um_s2,
            "true_mean_along_track_drag_um_s2": self.mean_along_track_drag_um_s2,
            "true_mean_drag_magnitude_um_s2": self.mean_drag_magnitude_um_s2,
            "drag_average_note": "along-track component (-a_drag . u, u = h_hat x r_hat, Eq. 11 of seed 000) "
            "of the NRLMSISE-00 drag the truth model applies, averaged over [0, T]",
            "noise_sigma_m": self.noise_sigma_m,
            "seed": self.seed,
            "forces": dataclasses.asdict(self.forces),
            "space_weather": self.space_weather,
            "measurement_count": int(self.times_s.size),
            "times_s": self.times_s,
            "positions_m": self.positions_m,
            "velocities_m_s": self.states[:, 3:],
            "runtime_s": self.runtime_s,
        }


# --------------------------------------------------------------------------------------


def simulate_truth(
    scenario: "Scenario",
    times_s=None,
    seed: int | None = None,
    include: ForceToggles | dict | None = None,
    *,
    accelerations_um_s2=None,
    noise_sigma_m: float | None = None,
    initial_state=None,
    dense_step_s: float = 10.0,
    propagation_config=None,
) -> TruthResult:
    """Propagate the high-fidelity truth (seed 000, Section 4) and draw noisy measurements.

    Args:
        scenario: orbit (initial osculating elements, epoch), spacecraft
            ([mass, drag_area, Cd, srp_area, Cr]), maneuver (segments, true accelerations,
            planned thrust directions) and measurement plan.
        times_s: measurement times, s since the epoch; default ``scenario.uniform_times_s()``.
        seed: seed for the measurement noise; default ``scenario.truth.seed``.
        include: :class:`ForceToggles` (or a dict of its fields applied on top of the
            scenario's ``[truth]`` settings); default the scenario's truth settings.
        accelerations_um_s2: per-segment thrust acceleration, um/s^2; default
            ``scenario.maneuver.true_acceleration_um_s2``.
        noise_sigma_m: per-axis noise, m; default ``truth.noise_sigma_m`` or
            ``measurements.sigma_m``.  Zero gives noise-free measurements.
        initial_state: (6,) GCRF state at t = 0 (m, m/s); default from the orbit elements.
        dense_step_s: spacing of the dense samples used for the drag average and figure, s.
        propagation_config: a ``brahe.NumericalPropagationConfig``; default
            :func:`inference.truth.forces.default_propagation_config` (RKF78, abs 1e-11, rel 1e-14).

    Returns:
        :class:`TruthResult`.

    Example:
        >>> truth = simulate_truth(load_scenario("seed000-example"))        # doctest: +SKIP
        >>> truth.measured_positions_m.shape, round(truth.mean_along_track_drag_um_s2, 2)  # doctest: +SKIP
        ((97, 3), 2.25)
    """
    t_start = time.perf_counter()
    if include is None:
        forces = ForceToggles.from_scenario(scenario)
    elif isinstance(include, dict):
        forces = ForceToggles.from_scenario(scenario, **include)
    elif isinstance(include, ForceToggles):
        forces = include
    else:
        raise TypeError(f"include: expected ForceToggles or dict, got {type(include).__name__}")

    T = scenario.maneuver.duration_s
    times = scenario.uniform_times_s() if times_s is None else check_times(times_s, "times_s")
    seed = scenario.truth.seed if seed is None else int(seed)
    sigma = noise_sigma_m
    if sigma is None:
        sigma = scenario.truth.noise_sigma_m if scenario.truth.noise_sigma_m is not None else scenario.measurements.sigma_m
    sigma = float(sigma)
    if sigma < 0:
        raise ValueError(f"noise_sigma_m: expected >= 0, got {sigma}")

    segments = scenario.maneuver.segments_s
    if accelerations_um_s2 is None:
        accelerations_um_s2 = scenario.maneuver.true_acceleration_um_s2
        if accelerations_um_s2 is None:
            raise ValueError(
                f"scenario '{scenario.name}': maneuver.true_acceleration_um_s2 is not set; the truth "
                "simulation needs the acceleration of each segment"
            )
    acc = np.asarray(accelerations_um_s2, dtype=float).reshape(-1)
    if acc.size != segments.shape[0]:
        raise ValueError(f"accelerations_um_s2: expected {segments.shape[0]} values (one per segment), got {acc.size}")
    acc_flown = acc * forces.thrust_scale if forces.thrust else np.zeros_like(acc)

    sw = scenario.truth
    space_weather = set_space_weather(sw.f107, sw.f107a, sw.kp)
    epoch = brahe_epoch(scenario.orbit.epoch)
    x0 = initial_state_eci(scenario.orbit) if initial_state is None else np.asarray(initial_state, dtype=float).reshape(6)

    sc = scenario.spacecraft
    params = spacecraft_parameters(sc, forces)
    cd = params[2]
    fconf = force_model_config(forces, params)
    thrust = thrust_control(segments, acc_flown * UM_S2, forces, epoch, scenario.maneuver.thrust_pitch_deg,
                            scenario.maneuver.thrust_yaw_deg)

    # one propagator per constant-thrust interval (no step straddles a switch), stopping at
    # every measurement time (measured states are integrator outputs, not interpolants)
    t_end = max(T, float(times[-1]))
    flown = segments + np.array([forces.thrust_start_offset_s, forces.thrust_end_offset_s])[None, :]
    if np.any(flown[:, 1] <= flown[:, 0]):
        raise ValueError("thrust_start_offset_s / thrust_end_offset_s: a segment would end before it starts")
    fire_total_h = float(np.sum(flown[:, 1] - flown[:, 0])) / 3600.0
    if forces.thrust_mass_depletion_per_h * fire_total_h >= 0.5:
        raise ValueError("thrust_mass_depletion_per_h: more than half the mass would be used")
    trajectory = propagate_piecewise(epoch, x0, fconf, params, [*times, t_end], thrust, propagation_config)
    # a time within check_times' tolerance below 0 (a designer's -1e-13 s) is the initial state
    states = np.array([trajectory.state(t) if t > 0.0 else x0 for t in times])

    rng = np.random.default_rng(seed)
    noise = rng.normal(0.0, 1.0, size=(times.size, 3)) * sigma
    measured = states[:, :3] + noise + np.asarray(forces.measurement_bias_m, dtype=float)[None, :]

    n_dense = max(2, int(math.ceil(T / dense_step_s)) + 1)
    dense_t = np.linspace(0.0, T, n_dense)
    dense_x = np.array([trajectory.state(t) for t in dense_t])
    if forces.drag and forces.drag_scale > 0:
        a_drag = drag_accelerations(epoch, dense_t, dense_x, sc.mass_kg, sc.drag_area_m2, cd, forces.drag_model)
        u = rsw_basis(dense_x[:, :3], dense_x[:, 3:])[:, 1]  # S, Eq. 11 of seed 000
        along = -np.sum(a_drag * u, axis=1) / UM_S2
        mag = np.linalg.norm(a_drag, axis=1) / UM_S2
        mean_along = float(np.trapezoid(along, dense_t) / T)
        mean_mag = float(np.trapezoid(mag, dense_t) / T)
    else:
        along = np.zeros(n_dense)
        mean_along = mean_mag = 0.0

    return TruthResult(
        scenario_name=scenario.name,
        epoch=scenario.orbit.epoch,
        initial_state=x0,
        times_s=times,
        states=states,
        measured_positions_m=measured,
        noise_sigma_m=sigma,
        seed=seed,
        segments_s=segments,
        accelerations_um_s2=acc_flown,
        forces=forces,
        duration_s=T,
        dense_times_s=dense_t,
        dense_states=dense_x,
        drag_along_track_um_s2=along,
        mean_along_track_drag_um_s2=mean_along,
        mean_drag_magnitude_um_s2=mean_mag,
        runtime_s=time.perf_counter() - t_start,
        space_weather=space_weather,
    )


