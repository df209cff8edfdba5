"""The derivative-of-EQ kernel for the along-track modelling error: sampled realisations
reproduce it, its step-averaged covariance matches brute-force quadrature, and its spectral
density vanishes at zero frequency."""

import numpy as np
import pytest

from inference.noise.kernels import ProcessNoise, kernel, step_average_covariance


def test_deq_samples_reproduce_kernel():
    t = np.arange(0.0, 4000.0, 2.0)
    pn = ProcessNoise(t, (0.0, 5.0, 0.0), (30.0, 20.0, 30.0), kinds=("eq", "deq", "eq"), dtype=np.float64)
    z = pn.sample(4000, np.random.default_rng(1))[:, :, 1]
    z = z - z.mean(axis=0)
    for lag_s in (0.0, 10.0, 20.0, 40.0):
        k = int(lag_s / 2.0)
        emp = np.mean(z[:, : z.shape[1] - k] * z[:, k:])
        expected = kernel("deq", lag_s, 5.0, 20.0)
        assert abs(emp - expected) < 0.05 * 25.0, (lag_s, emp, expected)
    assert kernel("deq", 20.0, 5.0, 20.0) == pytest.approx(0.0, abs=1e-12)  # (1 - 1) e^-1/2
    assert kernel("deq", 40.0, 5.0, 20.0) < 0  # the negative lobe EQ cannot represent


@pytest.mark.parametrize("kind,floor", [("eq", 0.0), ("deq", 0.0), ("deq", 0.7)])
def test_step_average_covariance_matches_quadrature(kind, floor):
    starts = np.array([0.0, 30.0, 75.0, 100.0])
    h = np.array([30.0, 45.0, 25.0, 60.0])
    C = step_average_covariance(starts, h, 4.0, 20.0, kind=kind, floor_um_s2=floor)
    # brute force: midpoint rule on 0.05 s cells
    d = 0.05
    pts = [np.arange(a + d / 2, a + hh, d) for a, hh in zip(starts, h)]
    Q = np.array([[kernel(kind, p[:, None] - q[None, :], 4.0, 20.0, floor).mean() for q in pts] for p in pts])
    np.testing.assert_allclose(C, Q, rtol=2e-4, atol=2e-4 * 16.0)


def test_deq_has_no_power_at_zero_frequency():
    lags = np.arange(-2000.0, 2000.0, 0.5)
    assert abs(np.trapezoid(kernel("deq", lags, 5.0, 20.0), lags)) < 1e-6 * 25.0 * 20.0
    assert np.trapezoid(kernel("eq", lags, 5.0, 20.0), lags) == pytest.approx(25.0 * 20.0 * np.sqrt(2 * np.pi))
