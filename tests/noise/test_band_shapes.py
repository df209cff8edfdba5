"""The band shapes of ``calibrate --error full`` (:mod:`inference.noise.band_shapes`): the
expected periodogram against a brute-force quadratic form, and the shape fit recovering the
narrow, envelope and flat weights of processes drawn from known kernels (exact Gaussian draws,
NumPy Cholesky), on two arc lengths and two orbital periods."""

from __future__ import annotations

import math

import numpy as np
import pytest

from inference.noise.band_fit import fit_full_kernels, periodogram
from inference.noise.band_shapes import expected_periodogram, fit_band_shapes, hann, shape_lines
from inference.noise.calibration import ErrorSeries
from inference.noise.kernels import AxisKernel, Band


@pytest.mark.parametrize("m, step, f", [(200, 5.0, 1 / 600.0), (151, 60.0, 0.0)])
def test_expected_periodogram_is_the_quadratic_form(m, step, f):
    """sum_jl w_j w_l k(t_j - t_l) e^(-2 pi i q (j - l) / m), normalised as the periodogram, for
    an even and an odd length; and it sums to k(0) as the periodogram sums to the mean square."""
    ker = AxisKernel("deq", 0.5, 40.0, 0.0, (Band(f, 900.0, 1.0),))
    t = np.arange(m) * step
    K = ker.value(t[:, None] - t[None, :])
    w = hann(m)
    E = np.exp(-2j * np.pi * np.outer(np.arange(m // 2 + 1), np.arange(m)) / m) * w
    brute = np.real(np.einsum("qi,ij,qj->q", E, K, E.conj())) * 2 / (m * np.sum(w**2))
    brute[0] /= 2
    if m % 2 == 0:
        brute[-1] /= 2
    p = expected_periodogram(ker.value, m, step)
    np.testing.assert_allclose(p, brute, rtol=1e-10, atol=1e-12 * brute.max())
    assert p.sum() == pytest.approx(ker.value(0.0), rel=1e-10)
    # the demeaned series x - mean(x): the same quadratic form with P K P, P = I - 1 1^T / m
    P = np.eye(m) - 1.0 / m
    brute_dm = np.real(np.einsum("qi,ij,qj->q", E, P @ K @ P, E.conj())) * 2 / (m * np.sum(w**2))
    brute_dm[0] /= 2
    if m % 2 == 0:
        brute_dm[-1] /= 2
    p_dm = expected_periodogram(ker.value, m, step, demeaned=True)
    np.testing.assert_allclose(p_dm, brute_dm, rtol=1e-9, atol=1e-11 * brute.max())
    # it sums to the window-weighted mean square of the demeaned series
    assert p_dm.sum() == pytest.approx(np.sum(w**2 * np.diag(P @ K @ P)) / np.sum(w**2), rel=1e-9)


def _draws(kernel_value, m, step, n, seed):
    t = np.arange(m) * step
    K = kernel_value(t[:, None] - t[None, :]) + 1e-9 * np.eye(m)
    L = np.linalg.cholesky(K)
    return (L @ np.random.default_rng(seed).standard_normal((m, n))).T


@pytest.mark.parametrize("period_s, hours", [(5560.0, 16.0), (5900.0, 10.0)])
def test_shape_fit_recovers_known_weights(period_s, hours):
    """A narrow 1 cpr line (variance 1.0), a flat floor in the 1 and 2 cpr bands (0.3, 0.2) and
    an envelope line at 2 cpr (0.4), no short kernel, 60 arcs: each band's total within 20 %
    (60 arcs of a narrow line are 120 degrees of freedom, ~13 %), the flat floors within 35 %,
    each line on the right shape (2x the other line shape), the empty 0 cpr band below 0.05."""
    f_orb, step = 1.0 / period_s, 60.0
    m = int(hours * 3600 / step)
    arc_s, env = m * step, period_s
    truth = {(1, "narrow"): 1.0, (1, "flat"): 0.3, (2, "flat"): 0.2, (2, "envelope"): 0.4}
    bands = [Band(fc * f_orb, L, math.sqrt(share * v)) for (k, sh), v in truth.items()
             for fc, L, share in shape_lines(k, sh, f_orb, arc_s, env)]
    ker = AxisKernel("eq", 0.0, 30.0, 0.0, tuple(bands))
    x = _draws(ker.value, m, step, 60, seed=int(hours) % 7)
    w, fitted = fit_band_shapes(list(x), step, f_orb, [0, 1, 2], AxisKernel("eq", 0.0, 30.0), env)
    for k in (0, 1, 2):
        total = sum(v for (kk, _), v in truth.items() if kk == k)
        got = sum(v for (kk, _), v in w.items() if kk == k)
        assert got == pytest.approx(total, rel=0.2, abs=0.05), k
    assert w[(1, "flat")] == pytest.approx(0.3, rel=0.35) and w[(2, "flat")] == pytest.approx(0.2, rel=0.35)
    assert w[(1, "narrow")] > 2 * w[(1, "envelope")] and w[(2, "envelope")] > 2 * w[(2, "narrow")]
    data = np.mean([periodogram(a, step)[1] for a in x], axis=0)
    assert fitted.sum() == pytest.approx(data[: fitted.size].sum(), rel=0.05)


def test_demeaned_fit_measures_the_lowest_bins():
    """Arcs whose mean a parameter absorbs (the along-track axis and the estimated drag): 60
    demeaned 16 h arcs of a flat floor in the 0 cpr band (0.3) under a narrow 1 cpr line
    (1.0).  Fitting bins 0 and 1 with the demeaned process's expected periodogram, without the
    narrow 0 cpr line the mean absorbs, recovers the 0 cpr band within 25 % and matches the
    data's two lowest bins within 20 %; skipping the two bins extrapolates 18x too much."""
    period_s, step = 5560.0, 60.0
    f_orb = 1.0 / period_s
    m = int(16 * 3600 / step)
    truth = {(0, "flat"): 0.3, (1, "narrow"): 1.0}
    bands = [Band(fc * f_orb, L, math.sqrt(share * v)) for (k, sh), v in truth.items()
             for fc, L, share in shape_lines(k, sh, f_orb, m * step, period_s)]
    ker = AxisKernel("eq", 0.0, 30.0, 0.0, tuple(bands))
    x = _draws(ker.value, m, step, 60, seed=5)
    x = x - x.mean(axis=1, keepdims=True)
    w, fitted = fit_band_shapes(list(x), step, f_orb, [0, 1], AxisKernel("eq", 0.0, 30.0), period_s, demeaned=True)
    ws, _ = fit_band_shapes(list(x), step, f_orb, [0, 1], AxisKernel("eq", 0.0, 30.0), period_s, skip_bins=2)
    assert w[(0, "flat")] == pytest.approx(0.3, rel=0.25)
    band0 = sum(v for (k, _), v in w.items() if k == 0)
    assert w[(0, "narrow")] == 0.0 and band0 == pytest.approx(0.3, rel=0.25)
    # skipping the two bins instead leaves the 0 cpr narrow line unmeasured: measured 5.5 here
    assert sum(v for (k, _), v in ws.items() if k == 0) > 3 * band0
    data = np.mean([periodogram(a, step)[1] for a in x], axis=0)
    np.testing.assert_allclose(fitted[:2], data[:2], rtol=0.2)


def test_fitted_shapes_follow_a_broadband_error_and_a_narrow_line():
    """Radial: broadband (white below 3.5 cpr); along-track: a pure 1 cpr sinusoid.  The fitted
    kernel's spectral density at 0 cpr is within 30 % of the measured flat level on the radial
    axis (the one-period line at 0 cpr puts ~2.5x there), and the along-track power at 0.8 cpr,
    where a pure line has none, is below 5 % of the line model's."""
    step, P = 30.0, 5560.0
    t = np.arange(0.0, 16 * 3600.0, step)
    rng = np.random.default_rng(3)
    X = np.fft.rfft(rng.standard_normal((8, t.size)), axis=1)
    f = np.fft.rfftfreq(t.size, step)
    X[:, f >= 3.5 / P] = 0.0
    radial = np.fft.irfft(X, t.size, axis=1)
    radial /= radial.std()
    level = 1.0 / (2 * 3.5 / P)  # two-sided density of unit variance spread over |f| < 3.5 cpr
    arcs = []
    for i in range(8):
        y = 0.01 * rng.standard_normal((t.size, 3))  # a short-kernel floor on every axis
        y[:, 0] += radial[i]
        y[:, 1] += np.cos(2 * np.pi * t / P + i)
        arcs.append(ErrorSeries(t, y, 30, 70))
    kw = dict(bands_cpr=(0, 1, 2, 3), kinds=("eq", "eq", "eq"), other_arcs=arcs[1:])
    fits, fitted, _ = fit_full_kernels(arcs[0], step, 1.0 / P, **kw)
    _, line, _ = fit_full_kernels(arcs[0], step, 1.0 / P, band_shapes="line", **kw)

    def density(bands, axis, f_cpr):
        return sum(Band(b[0] / P, b[1], b[2][axis]).spectral_density(f_cpr / P) for b in bands if b[2][axis] > 0)

    assert density(fitted, 0, 0.0) == pytest.approx(level, rel=0.3)
    assert density(line, 0, 0.0) > 1.8 * density(fitted, 0, 0.0)
    assert density(fitted, 1, 0.8) < 0.05 * density(line, 1, 0.8)
    with pytest.raises(ValueError, match="band_shapes: expected one of fitted, line"):
        fit_full_kernels(arcs[0], step, 1.0 / P, band_shapes="wide", **kw)
    with pytest.raises(ValueError, match="mean_bins: expected 'skip' or 'model'"):
        fit_full_kernels(arcs[0], step, 1.0 / P, mean_bins="drop", **kw)
    # the along-track axis with its mean absorbed: "model" fits its lowest bins, the radial is unchanged
    _, modelled, _ = fit_full_kernels(arcs[0], step, 1.0 / P, absorbed_mean_axes=(1,), mean_bins="model", **kw)
    assert density(modelled, 0, 0.0) == pytest.approx(density(fitted, 0, 0.0), rel=1e-9)
    assert density(modelled, 1, 0.8) < 0.05 * density(line, 1, 0.8)
    with pytest.raises(ValueError, match="band_centres: 'centroid'.*band_shapes='line'"):
        fit_full_kernels(arcs[0], step, 1.0 / P, band_centres="centroid", **kw)
