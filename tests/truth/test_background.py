"""Truths simulated in a worker process (inference.truth.background) against the same call here."""

import numpy as np
import pytest

from inference.truth.background import simulate_in_background
from inference.truth.simulate import simulate_truth


def test_background_truth_is_the_foreground_one(simulated_arc):
    sc, truth = simulated_arc
    future = simulate_in_background(sc)
    again = future.result(timeout=300)
    np.testing.assert_array_equal(again.times_s, truth.times_s)
    np.testing.assert_array_equal(again.measured_positions_m, truth.measured_positions_m)
    assert again.mean_along_track_drag_um_s2 == truth.mean_along_track_drag_um_s2
    other = simulate_in_background(sc, seed=sc.truth.seed + 1).result(timeout=300)
    np.testing.assert_array_equal(other.states, truth.states)  # the same trajectory, other noise
    noise = np.abs(other.measured_positions_m - truth.measured_positions_m)
    assert noise.min() > 0 and noise.max() < 10 * sc.measurements.sigma_m


def test_background_truth_raises_the_simulations_error(short_arc):
    future = simulate_in_background(short_arc, times_s=[-10.0, 5.0])
    with pytest.raises(ValueError) as direct:
        simulate_truth(short_arc, times_s=[-10.0, 5.0])
    with pytest.raises(ValueError) as background:
        future.result(timeout=300)
    assert str(background.value) == str(direct.value)
