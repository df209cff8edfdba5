"""Gaussian-process modelling error (Eq. 10 of seed 000): the sample covariance reproduces
the kernel, draws are reproducible, and the full-size draw is fast."""

from __future__ import annotations

import time

import numpy as np
import pytest

from inference.noise.kernels import AxisKernel, axis_kernels
from inference.noise.sampling import (
    ProcessNoise,
    process_noise_members,
    sample_autocovariance,
    sample_process_noise,
)

SCALES = (6.780, 4.763, 4.788)
LENGTHS = (20.0, 10.0, 40.0)  # lags L/2, L, 2L fall on the 1 s grid
TIMES = np.arange(0.0, 600.0, 1.0)


def eq_kernel(dt_s, tau, L):
    return AxisKernel("eq", tau, L).value(dt_s)


def test_eq_kernel_values():
    assert eq_kernel(0.0, 2.0, 30.0) == pytest.approx(4.0)
    assert eq_kernel(30.0, 2.0, 30.0) == pytest.approx(4.0 * np.exp(-0.5))
    assert eq_kernel(60.0, 2.0, 30.0) == pytest.approx(4.0 * np.exp(-2.0))


def _check_kernel(x, dt_s, rel_tol=0.03):
    """Pooled sample autocovariance vs Eq. 10 at lags 0, L/2, L, 2L, per axis.

    Tolerance 3 % of tau^2: with ~1e3 paths x 600 s the pooled estimate has ~1e5 / (2.5 L)
    effectively independent products, a standard error below 1 %."""
    for k, (tau, L) in enumerate(zip(SCALES, LENGTHS)):
        lags = np.array([0.0, L / 2, L, 2 * L])
        j = np.round(lags / dt_s).astype(int)
        c = sample_autocovariance(x[:, :, k], int(j.max()))[j]
        expected = eq_kernel(lags, tau, L)
        np.testing.assert_allclose(c, expected, atol=rel_tol * tau**2, err_msg=f"axis {k}")


def test_circulant_covariance_matches_kernel():
    x = sample_process_noise(TIMES, SCALES, LENGTHS, 1500, np.random.default_rng(1), dtype=np.float64)
    assert x.shape == (1500, TIMES.size, 3)
    assert ProcessNoise(TIMES, axis_kernels(SCALES, LENGTHS)).uniform
    _check_kernel(x, 1.0)
    # mean zero, axes independent
    assert np.abs(x.mean(axis=(0, 1))).max() < 0.05 * min(SCALES)
    cross = np.mean(x[:, :, 0] * x[:, :, 1]) / (SCALES[0] * SCALES[1])
    assert abs(cross) < 0.02


def test_members_covariance_matches_kernel():
    x = process_noise_members(TIMES, SCALES, LENGTHS, seed=5, indices=range(1500), dtype=np.float64)
    _check_kernel(x, 1.0)


def test_cholesky_fallback_for_irregular_times():
    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0.0, 300.0, 120))
    t = t[np.concatenate([[True], np.diff(t) > 1e-3])]
    pn = ProcessNoise(t, axis_kernels(SCALES, LENGTHS), dtype=np.float64)
    assert not pn.uniform
    x = pn.sample(6000, np.random.default_rng(4))
    for k, (tau, L) in enumerate(zip(SCALES, LENGTHS)):
        emp = x[:, :, k].T @ x[:, :, k] / x.shape[0]
        K = eq_kernel(t[:, None] - t[None, :], tau, L)
        # the standard error of one entry is <= sqrt(2/6000) tau^2 = 0.018 tau^2
        assert np.abs(emp - K).max() < 0.1 * tau**2


def test_lattice_subset_uses_the_embedding():
    """Times on a uniform lattice with points missing: exact circulant path on the full grid."""
    rng = np.random.default_rng(8)
    t = np.sort(rng.choice(np.arange(0.0, 400.0, 2.0), 90, replace=False))
    pn = ProcessNoise(t, axis_kernels(SCALES, LENGTHS), dtype=np.float64)
    assert pn.uniform and pn.dt_s == pytest.approx(min(np.diff(t)))
    for x in (pn.sample(6000, np.random.default_rng(9)), pn.members(2, range(6000))):
        for k, (tau, L) in enumerate(zip(SCALES, LENGTHS)):
            emp = x[:, :, k].T @ x[:, :, k] / x.shape[0]
            K = eq_kernel(t[:, None] - t[None, :], tau, L)
            assert np.abs(emp - K).max() < 0.1 * tau**2


def test_reproducible_from_seed():
    a = sample_process_noise(TIMES, SCALES, LENGTHS, 7, 42)
    b = sample_process_noise(TIMES, SCALES, LENGTHS, 7, np.random.default_rng(42))
    np.testing.assert_array_equal(a, b)
    c = sample_process_noise(TIMES, SCALES, LENGTHS, 7, 43)
    assert not np.allclose(a, c)
    assert a.dtype == np.float32


def test_member_paths_do_not_depend_on_the_batch():
    pn = ProcessNoise(TIMES, axis_kernels(SCALES, LENGTHS))
    batch = pn.members(9, [0, 1, 2, 3, 10])
    np.testing.assert_array_equal(pn.member(9, 10), batch[4])
    np.testing.assert_array_equal(pn.members(9, [3, 1])[0], batch[3])
    assert not np.allclose(pn.member(10, 10), batch[4])
    many = pn.members(9, range(300), chunk=64)  # chunking does not change paths
    np.testing.assert_array_equal(many[[0, 1, 2, 3]], batch[:4])


def test_zero_scale_axis_and_validation():
    x = sample_process_noise(TIMES, (1.0, 0.0, 1.0), LENGTHS, 3, 0)
    assert np.all(x[:, :, 1] == 0.0)
    with pytest.raises(ValueError, match="scale_um_s2"):
        axis_kernels((1.0, 2.0), LENGTHS)
    with pytest.raises(ValueError, match="length_s"):
        axis_kernels(SCALES, (1.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="increasing"):
        ProcessNoise([0.0, 2.0, 1.0], axis_kernels(SCALES, LENGTHS))
    with pytest.raises(ValueError, match="kernels"):
        ProcessNoise(TIMES, axis_kernels(SCALES, LENGTHS)[:2])


def test_sixteen_hour_grid_is_fast():
    """500 members x 11521 times x 3 axes (16 h at 5 s), seed 000 Table 3 kernels."""
    t = np.arange(0.0, 57600.0 + 1e-9, 5.0)
    t0 = time.perf_counter()
    x = sample_process_noise(t, SCALES, (26.8, 20.7, 42.4), 500, 0)
    elapsed = time.perf_counter() - t0
    assert x.shape == (500, 11521, 3)
    assert elapsed < 5.0, elapsed
    np.testing.assert_allclose(x.std(axis=(0, 1), dtype=np.float64), SCALES, rtol=0.02)


@pytest.mark.slow
def test_full_ensemble_draw_time():
    """The full 2500 x 11521 x 3 draw (345 MB float32): measured ~2-3 s on 2 cores."""
    t = np.arange(0.0, 57600.0 + 1e-9, 5.0)
    t0 = time.perf_counter()
    x = sample_process_noise(t, SCALES, (26.8, 20.7, 42.4), 2500, 0)
    assert time.perf_counter() - t0 < 10.0
    assert x.nbytes < 400e6


# --------------------------------------------------------------------------------------
# calibration (seed 000 Sections 5-6) on a short arc
# --------------------------------------------------------------------------------------

# the same fit with brahe over 16 h (the brief's reference; measured here 7.27/29.4,
# 4.92/21.0, 5.34/49.9)
BRAHE_REFERENCE = {"scale_um_s2": (7.39, 5.09, 5.34), "length_s": (28.8, 20.3, 49.7)}


@pytest.fixture(scope="module")
def short_calibration(seed000):
    from inference.workflows.calibrate import calibrate_gp

    return calibrate_gp(seed000, degree=30, hours=1.5, step_s=5.0)


def test_calibration_short_arc_near_reference(short_calibration):
    cal = short_calibration
    assert cal.series.error_rsw_um_s2.shape == (1081, 3)
    for got, ref in zip(cal.scale_um_s2, BRAHE_REFERENCE["scale_um_s2"]):
        assert ref / 1.5 < got < ref * 1.5
    for got, ref in zip(cal.length_s, BRAHE_REFERENCE["length_s"]):
        assert ref / 1.5 < got < ref * 1.5
    # radial error is the largest, as in seed 000 Table 3
    assert cal.scale_um_s2[0] == max(cal.scale_um_s2)
    snippet = cal.toml_snippet()
    assert "gp_scale_um_s2 = [" in snippet and "gp_length_s = [" in snippet


def test_fit_eq_length_recovers_a_known_length():
    from inference.noise.calibration import autocorrelation, fit_length

    t = np.arange(0.0, 20000.0, 5.0)
    x = sample_process_noise(t, 3.0, 30.0, 1, 11, dtype=np.float64)[0, :, 0]
    rho = autocorrelation(x, 12)
    L, _ = fit_length(np.arange(13) * 5.0, rho, 60.0)
    assert L == pytest.approx(30.0, rel=0.1)


def test_calibrate_command_writes_kernel(tmp_path):
    import argparse
    import json

    from oed.cli import inference_commands as commands

    parser = argparse.ArgumentParser()
    commands.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["calibrate", "seed000-example", "--degree", "20", "--hours", "0.5",
                              "--scenario-kernel", "fitted", "--out", str(tmp_path)])
    assert args.handler(args) == 0
    data = json.loads((tmp_path / "gp_kernel.json").read_text())
    assert set(data["axes"]) == {"radial", "along_track", "cross_track"}
    assert len(data["gp_scale_um_s2"]) == 3 and data["degree"] == 20
    assert "[inference]" in data["toml"]
    assert (tmp_path / "gp_kernel.png").stat().st_size > 0
