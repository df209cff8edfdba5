"""``gp_kernel.png`` draws the series that was fitted and the fitted kernel: the plotted
kernel lines read back from the matplotlib axes equal the fitted scenario's
:class:`~inference.noise.kernels.AxisKernel` (``scenario_calibrated.toml`` of
``scenario_kernel="fitted"``) at the
plotted lags and frequencies; built here by hand from the calibration's numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from inference.noise.band_fit import fit_full_kernels
from inference.noise.calibration import (
    CalibrationResult,
    ErrorSeries,
    fit_gravity_kernels,
)
from inference.noise.kernels import AxisKernel, Band, scenario_kernels
from inference.noise.sampling import sample_process_noise
from inference.workflows.calibrate import write_calibration_outputs
from inference.workflows.calibration_figure import calibration_figure
from oed.scenario import load_scenario

STEP_S = 5.0


def _series(seed000, hours):
    """A synthetic modelling error: EQ noise plus once- and twice-per-revolution lines."""
    t = np.arange(0.0, hours * 3600.0, STEP_S)
    f_orb = seed000.orbit.mean_motion_rad_s / (2 * math.pi)
    x = sample_process_noise(t, (3.0, 2.0, 1.5), (30.0, 20.0, 45.0), 1, 3, dtype=np.float64)[0]
    x += np.outer(np.cos(2 * math.pi * f_orb * t + 0.3), [1.0, 2.0, 0.5])
    x += np.outer(np.sin(4 * math.pi * f_orb * t), [0.5, 0.0, 0.8])
    return ErrorSeries(t, x, 30, 70), f_orb


def _lines(fig, row, gid):
    axes = np.asarray(fig.axes).reshape(3, 3)
    out = []
    for ax in axes[row]:
        (line,) = [ln for ln in ax.get_lines() if ln.get_gid() == gid]
        out.append((np.asarray(line.get_xdata(), dtype=float), np.asarray(line.get_ydata(), dtype=float)))
    return out


def test_full_figure_draws_the_kernel_in_use_with_its_bands(seed000, tmp_path):
    series, f_orb = _series(seed000, hours=8.0)
    fits, bands, table = fit_full_kernels(series, STEP_S, f_orb, bands_cpr=(0, 1, 2), kinds=("deq", "deq", "deq"))
    cal = CalibrationResult(seed000.name, series, fits, 8.0, STEP_S, 0.0, error="full", bands=bands, band_table=table)
    files = write_calibration_outputs(cal, tmp_path, scenario=seed000, figure=False, scenario_kernel="fitted")
    in_use = scenario_kernels(load_scenario(files["scenario_toml"]))
    # the same kernels from the calibration's numbers (rounded as written) and cpr -> Hz by hand
    settings = cal.inference_settings()
    by_hand = [AxisKernel("deq", settings["gp_scale_um_s2"][j], settings["gp_length_s"][j],
                          bands=tuple(Band(b["frequency_cpr"] * f_orb, b["length_s"], b["scale_um_s2"][j])
                                      for b in settings["gp_bands"] if b["scale_um_s2"][j]))
               for j in range(3)]
    fig = calibration_figure(cal, seed000)
    for j, (lags_s, rho) in enumerate(_lines(fig, 1, "kernel-correlation")):
        assert lags_s[0] == STEP_S and lags_s[-1] >= 2 / f_orb - STEP_S  # out to two orbits
        np.testing.assert_allclose(rho, in_use[j].correlation(lags_s), rtol=0, atol=1e-12)
        np.testing.assert_allclose(rho, by_hand[j].correlation(lags_s), rtol=0, atol=1e-12)
        # the bands matter: an orbit away the short kernel alone has decayed, the kernel has not
        orbit = np.argmin(np.abs(lags_s - 1.0 / f_orb))
        assert rho[orbit] > 0.03 and abs(AxisKernel("deq", 1.0, in_use[j].length_s).correlation(lags_s[orbit])) < 1e-6
    for j, (cpr, psd) in enumerate(_lines(fig, 2, "kernel-spectrum")):
        np.testing.assert_allclose(psd, 2 * by_hand[j].spectral_density(cpr * f_orb), rtol=1e-12)
    # the expected periodogram: a kernel series' periodogram sums to its variance (bin 0 not drawn)
    for j, (cpr, p) in enumerate(_lines(fig, 2, "kernel-expected-periodogram")):
        df = (cpr[1] - cpr[0]) * f_orb
        assert p.sum() * df == pytest.approx(by_hand[j].variance_um2_s4, rel=0.02)
    axes = np.asarray(fig.axes).reshape(3, 3)
    assert "whole model error" in fig._suptitle.get_text()
    assert [ax.get_ylabel() for ax in axes[:, 1]] == ["along-track error [um/s^2]", "autocorrelation [-]",
                                                     "one-sided PSD [(um/s^2)^2/Hz]"]
    assert [ax.get_xlabel() for ax in axes[:, 0]] == ["time since epoch [h]", "lag [s]",
                                                     "frequency [cycles per revolution]"]
    assert all(ax.get_legend() is not None for ax in axes.ravel())
    np.testing.assert_array_equal(axes[0, 2].get_lines()[0].get_ydata(), series.error_rsw_um_s2[:, 2])


def test_gravity_figure_draws_the_eq_fit(seed000):
    series, _ = _series(seed000, hours=2.0)
    cal = CalibrationResult(seed000.name, series, fit_gravity_kernels(series, STEP_S), 2.0, STEP_S, 0.0)
    fig = calibration_figure(cal, seed000)
    assert "gravity error, degree 30 minus 70" in fig._suptitle.get_text()
    for (lags_s, rho), f in zip(_lines(fig, 1, "kernel-correlation"), cal.fits):
        np.testing.assert_allclose(rho, np.exp(-0.5 * (lags_s / round(f.length_s, 2)) ** 2), rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="scenario: the figure draws the calibrated scenario's kernels"):
        write_calibration_outputs(cal, "unused")
    with pytest.raises(ValueError, match="scenario_kernel: expected one of empirical, fitted, got 'auto'"):
        write_calibration_outputs(cal, "unused", scenario=seed000, scenario_kernel="auto")
