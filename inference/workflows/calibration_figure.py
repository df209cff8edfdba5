"""``gp_kernel.png`` of ``thrust-oed calibrate``: the series the kernels were fitted to (the
gravity-truncation error, or with ``--error full`` the whole model error), its sample
autocorrelation and its spectrum, each axis with the fitted kernel overlaid, as a scenario
carries it (``calibrate --scenario-kernel fitted``'s ``scenario_calibrated.toml``, through
:func:`inference.noise.kernels.scenario_kernels`: the short EQ / derivative-of-EQ kernel of
Eq. 10 of seed 000 plus the band terms), seed 000 Figs. 1 and 3 extended to long lags and
to the spectrum.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from inference.noise.band_fit import periodogram
from inference.noise.band_shapes import expected_periodogram
from inference.noise.calibration import AXES, CalibrationResult, autocorrelation
from inference.noise.kernels import AxisKernel, scenario_kernels
from inference.workflows.figures import pyplot, save_figure
from oed.scenario import Scenario, scenario_from_dict

__all__ = ["calibrated_kernels", "calibration_figure", "plot_calibration"]

LAG_ORBITS = 2.0  # the autocorrelation is drawn out to two orbital periods (the bands' reach)


def calibrated_kernels(cal: CalibrationResult, scenario: Scenario) -> tuple[AxisKernel, AxisKernel, AxisKernel]:
    """The fitted kernels (``cal.calibrated_scenario(scenario)``, the ``[inference]`` that
    ``calibrate --scenario-kernel fitted`` writes to ``scenario_calibrated.toml``), radial /
    along-track / cross-track."""
    return scenario_kernels(scenario_from_dict(cal.calibrated_scenario(scenario)))


def _describe(kernel: AxisKernel) -> str:
    text = f"{kernel.kind.upper()} tau {kernel.scale_um_s2:.2f} um/s^2, L {kernel.length_s:.1f} s"
    return text + (f" + {len(kernel.bands)} bands" if kernel.bands else "")


def calibration_figure(cal: CalibrationResult, scenario: Scenario):
    """The calibration figure: per axis (columns) the fitted series, its sample
    autocorrelation against lag (log axis, out to two orbital periods) and its one-sided
    spectral density (Hann periodogram, :func:`inference.noise.band_fit.periodogram`),
    with the fitted kernel (:func:`calibrated_kernels`) overlaid; with band terms also the
    short kernel alone.

    Lines of the overlay carry matplotlib gids: ``"kernel-correlation"`` (the kernel's
    :meth:`~inference.noise.kernels.AxisKernel.correlation` at the plotted lags, s) and
    ``"kernel-spectrum"`` (``2 S(f)``, :meth:`~inference.noise.kernels.AxisKernel.spectral_density`,
    against cycles per revolution, on a fine grid that holds the band lines) and
    ``"kernel-expected-periodogram"`` (the periodogram a series of the kernel would show on this
    arc and window, :func:`inference.noise.band_shapes.expected_periodogram`: the like-for-like
    comparison with the measured one).

    Args:
        cal: the calibration.
        scenario: the calibrated scenario (its orbit gives the orbital frequency).

    Returns:
        The matplotlib figure (3 x 3 axes).
    """
    plt = pyplot()
    kernels = calibrated_kernels(cal, scenario)
    f_orb = scenario.orbit.mean_motion_rad_s / (2.0 * math.pi)
    s, step = cal.series, cal.step_s
    what = (f"gravity error, degree {s.degree} minus {s.reference_degree}" if cal.error == "gravity"
            else f"whole model error, truth minus model (degree {s.degree} gravity)")
    max_j = min(int(LAG_ORBITS / (f_orb * step)), s.times_s.size // 2)
    lags_s = np.arange(1, max_j + 1) * step
    fig, axes = plt.subplots(3, 3, figsize=(14, 10))
    for j, (axis, kernel, fit) in enumerate(zip(AXES, kernels, cal.fits)):
        x = s.error_rsw_um_s2[:, j]
        label = axis.replace("_", "-")
        ax = axes[0, j]
        ax.plot(s.times_s / 3600.0, x, lw=0.4, color="C0", label=f"series (std {np.std(x):.2f} um/s^2)")
        ax.set_xlabel("time since epoch [h]")
        ax.set_ylabel(f"{label} error [um/s^2]")
        ax.set_title(label)
        ax.legend(fontsize=7, loc="upper right")

        ax = axes[1, j]
        ax.semilogx(lags_s, autocorrelation(x, max_j)[1:], ".", ms=2, color="C0", label="sample autocorrelation")
        ax.semilogx(lags_s, kernel.correlation(lags_s), "-", color="C3", lw=1.2, gid="kernel-correlation",
                    label=f"fitted kernel: {_describe(kernel)}")
        if kernel.bands:
            short = dataclasses.replace(kernel, bands=())
            ax.semilogx(lags_s, short.value(lags_s) / kernel.variance_um2_s4, "--", color="C2", lw=1.0,
                        label="its short kernel alone")
        ax.axvline(fit.fit_max_lag_s, color="0.6", ls=":", lw=1, label=f"fit range {fit.fit_max_lag_s:g} s")
        ax.axhline(0.0, color="0.8", lw=0.6)
        ax.set_xlabel("lag [s]")
        ax.set_ylabel("autocorrelation [-]")
        ax.legend(fontsize=7, loc="upper right")

        ax = axes[2, j]
        f_hz, p = periodogram(x, step)
        f_hz, density = f_hz[1:], p[1:] / (f_hz[1] - f_hz[0])
        ax.loglog(f_hz / f_orb, density, lw=0.4, color="C0", label="periodogram (Hann)")
        fine = np.union1d(np.geomspace(f_hz[0], f_hz[-1], 4000),  # narrow band lines fall between the bins
                          [b.frequency_hz for b in kernel.bands if f_hz[0] <= b.frequency_hz <= f_hz[-1]])
        ax.loglog(fine / f_orb, 2.0 * kernel.spectral_density(fine), "-", color="C3", lw=1.2, gid="kernel-spectrum",
                  label="fitted kernel, 2 S(f)")
        expected = expected_periodogram(kernel.value, x.size, step)[1:] / (f_hz[1] - f_hz[0])
        ax.loglog(f_hz / f_orb, expected, "-", color="k", lw=0.8, alpha=0.7, gid="kernel-expected-periodogram",
                  label="its expected periodogram on this arc")
        if kernel.bands:
            ax.loglog(f_hz / f_orb, 2.0 * dataclasses.replace(kernel, bands=()).spectral_density(f_hz), "--",
                      color="C2", lw=1.0, label="its short kernel alone")
        top = 10.0 * max(density.max(), 2.0 * float(kernel.spectral_density(f_hz).max()))
        ax.set_ylim(top * 1e-9, top)
        ax.set_xlabel("frequency [cycles per revolution]")
        ax.set_ylabel("one-sided PSD [(um/s^2)^2/Hz]")
        ax.legend(fontsize=7, loc="lower left")
    fig.suptitle(f"{cal.scenario_name}: {what} ({s.times_s[-1] / 3600.0:g} h at {step:g} s); the kernel "
                 "fitted to it (gp_kernel.json; scenario_calibrated.toml with --scenario-kernel fitted)", fontsize=10)
    return fig


def plot_calibration(cal: CalibrationResult, scenario: Scenario, path: str | Path) -> Path:
    """Write :func:`calibration_figure` to ``path`` (PNG).

    Args:
        cal: the calibration.
        scenario: the calibrated scenario.
        path: the PNG file to write.

    Returns:
        ``path``.
    """
    return save_figure(calibration_figure(cal, scenario), path, dpi=110)
