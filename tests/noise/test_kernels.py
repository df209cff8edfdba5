"""The derivative-of-EQ kernel for the along-track modelling error: sampled realisations
reproduce it, its step-averaged covariance matches brute-force quadrature, and its spectral
density vanishes at zero frequency."""

import numpy as np
import pytest

from inference.noise.kernels import AxisKernel, Band, axis_kernels
from inference.noise.sampling import ProcessNoise


def test_deq_samples_reproduce_kernel():
    t = np.arange(0.0, 4000.0, 2.0)
    pn = ProcessNoise(t, axis_kernels((0.0, 5.0, 0.0), (30.0, 20.0, 30.0), kinds=("eq", "deq", "eq")), dtype=np.float64)
    z = pn.sample(4000, np.random.default_rng(1))[:, :, 1]
    z = z - z.mean(axis=0)
    for lag_s in (0.0, 10.0, 20.0, 40.0):
        k = int(lag_s / 2.0)
        emp = np.mean(z[:, : z.shape[1] - k] * z[:, k:])
        expected = AxisKernel("deq", 5.0, 20.0).value(lag_s)
        assert abs(emp - expected) < 0.05 * 25.0, (lag_s, emp, expected)
    assert AxisKernel("deq", 5.0, 20.0).value(20.0) == pytest.approx(0.0, abs=1e-12)  # (1 - 1) e^-1/2
    assert AxisKernel("deq", 5.0, 20.0).value(40.0) < 0  # the negative lobe EQ cannot represent


@pytest.mark.parametrize("kind,floor", [("eq", 0.0), ("deq", 0.0), ("deq", 0.7)])
def test_step_average_covariance_matches_quadrature(kind, floor):
    starts = np.array([0.0, 30.0, 75.0, 100.0])
    h = np.array([30.0, 45.0, 25.0, 60.0])
    ker = AxisKernel(kind, 4.0, 20.0, floor)
    C = ker.step_average_covariance(starts, h)
    # brute force: midpoint rule on 0.05 s cells
    d = 0.05
    pts = [np.arange(a + d / 2, a + hh, d) for a, hh in zip(starts, h)]
    Q = np.array([[ker.value(p[:, None] - q[None, :]).mean() for q in pts] for p in pts])
    np.testing.assert_allclose(C, Q, rtol=2e-4, atol=2e-4 * 16.0)


def test_deq_has_no_power_at_zero_frequency():
    lags = np.arange(-2000.0, 2000.0, 0.5)
    assert abs(np.trapezoid(AxisKernel("deq", 5.0, 20.0).value(lags), lags)) < 1e-6 * 25.0 * 20.0
    assert np.trapezoid(AxisKernel("eq", 5.0, 20.0).value(lags), lags) == pytest.approx(25.0 * 20.0 * np.sqrt(2 * np.pi))


def test_spectral_density_is_the_fourier_transform_of_the_kernel():
    """S(f) of every component (deq short kernel, floor, 0 and 2 cpr bands) against a
    brute-force cosine transform of k(dt): an independent NumPy reference."""
    F1 = 1.0 / 5600.0
    ker = AxisKernel("deq", 3.0, 40.0, 0.8, (Band(0.0, 5600.0, 0.4), Band(2 * F1, 5600.0, 1.0)))
    dt = 1.0
    lags = np.arange(-80000.0, 80000.0 + dt / 2, dt)
    k = ker.value(lags)
    for f in (0.0, F1, 2 * F1, 3 * F1, 1.0 / 200.0, 1.0 / 60.0):
        ref = np.sum(k * np.cos(2 * np.pi * f * lags)) * dt
        assert float(ker.spectral_density(f)) == pytest.approx(ref, rel=1e-6, abs=1e-9 * 5600.0), f
    # EQ at zero frequency: tau^2 L sqrt(2 pi)
    assert float(AxisKernel("eq", 5.0, 20.0).spectral_density(0.0)) == pytest.approx(25.0 * 20.0 * np.sqrt(2 * np.pi))


def test_band_variance_sums_to_the_kernel_variance():
    """2 int_0^inf S df = k(0); a band of an EQ kernel against the closed form with erf."""
    from scipy.special import erf

    ker = AxisKernel("eq", 4.0, 20.0)
    assert ker.band_variance(0.0, 0.2) == pytest.approx(16.0, rel=1e-6)
    assert AxisKernel("deq", 4.0, 20.0, 1.5).band_variance(0.0, 0.2) == pytest.approx(16.0 + 2.25, rel=1e-6)
    lo, hi = 0.002, 0.01
    c = 2 * np.pi * 20.0 / np.sqrt(2.0)  # S_eq / (tau^2 L sqrt(2 pi)) = exp(-(c f)^2)
    exact = 16.0 * 20.0 * np.sqrt(2 * np.pi) * np.sqrt(np.pi) / c * (erf(c * hi) - erf(c * lo))
    assert ker.band_variance(lo, hi) == pytest.approx(exact, rel=1e-5)
    with pytest.raises(ValueError, match="lo_hz"):
        ker.band_variance(0.01, 0.002)


def test_correlation_and_variance():
    ker = AxisKernel("eq", 2.0, 30.0, 1.0, (Band(0.0, 3000.0, 0.5),))
    assert ker.variance_um2_s4 == pytest.approx(4.0 + 1.0 + 0.25)
    lags = np.array([0.0, 30.0, 300.0])
    expected = (5.0 * np.exp(-0.5 * (lags / 30.0) ** 2) + 0.25 * np.exp(-0.5 * (lags / 3000.0) ** 2)) / 5.25
    np.testing.assert_allclose(ker.correlation(lags), expected, rtol=1e-12)
    assert ker.reach_s == 3000.0
    assert AxisKernel("eq", 0.0, 30.0, 0.0, (Band(0.0, 3000.0, 0.0),)).is_zero


def test_deq_length_fit_recovers_a_known_length():
    from inference.noise.calibration import fit_length

    lags = np.arange(0.0, 65.0, 5.0)
    rho = AxisKernel("deq", 1.0, 25.0).correlation(lags)
    L, res = fit_length(lags, rho, 60.0, "deq")
    assert L == pytest.approx(25.0, rel=1e-6) and res < 1e-8
    with pytest.raises(ValueError, match="kind"):
        fit_length(lags, rho, 60.0, "matern")


@pytest.mark.parametrize("args,match", [(("rq", 1.0, 10.0), "kind"), (("eq", -1.0, 10.0), "scale_um_s2"),
                                        (("eq", 1.0, 0.0), "length_s"), (("eq", 1.0, 10.0, np.nan), "floor_um_s2")])
def test_axis_kernel_rejects_bad_values(args, match):
    with pytest.raises(ValueError, match=match) as err:
        AxisKernel(*args)
    assert "np.float64" not in str(err.value)


def test_axis_kernels_validation():
    with pytest.raises(ValueError, match="kinds"):
        axis_kernels(1.0, 10.0, kinds=("eq", "deq"))
    with pytest.raises(ValueError, match="floor_um_s2"):
        axis_kernels(1.0, 10.0, floor_um_s2=(0.0, -1.0, 0.0))
    k = axis_kernels(1.0, 10.0, bands=((1e-4, 5600.0, (0.0, 0.3, 0.0)),))
    assert [len(a.bands) for a in k] == [0, 1, 0] and k[1].bands[0] == Band(1e-4, 5600.0, 0.3)
