"""Calibration of the Gaussian-process modelling error (seed 000, Sections 5-6).

A nearby orbit (the scenario's) is propagated with brahe using the degree-70 JGM-3 field;
along it the acceleration error of the inference model's truncated field (degree N,
default 30) against degree 70 is evaluated with ``brahe.accel_gravity_spherical_harmonics``
and projected on radial, along-track (h_hat x r_hat, Eq. 11 of seed 000) and cross-track.
Per axis the scale tau of Eq. 10 is the standard deviation of the error (seed 000 Fig. 2)
and the length L the least-squares fit of the exponentiated quadratic
exp(-0.5 (dt/L)^2) to the sample autocorrelation over lags up to ~1 min (seed 000 Fig. 3:
the EQ kernel represents the autocorrelation only at short lags).

Seed 000 Table 3 (GMAT): 6.780 / 26.8 s, 4.763 / 20.7 s, 4.788 / 42.4 s (R, T, N).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from oed.constants import UM_S2

if TYPE_CHECKING:  # pragma: no cover
    from oed.scenario import Scenario

__all__ = [
    "AXES",
    "GravityErrorSeries",
    "KernelFit",
    "CalibrationResult",
    "gravity_error_series",
    "autocorrelation",
    "fit_eq_length",
    "calibrate_gp",
    "write_calibration_outputs",
    "plot_calibration",
]

AXES = ("radial", "along_track", "cross_track")
SEED000_TABLE3 = {"scale_um_s2": (6.780, 4.763, 4.788), "length_s": (26.8, 20.7, 42.4)}


@dataclass
class GravityErrorSeries:
    """Truncation error a_N - a_ref along an orbit.

    Attributes:
        times_s: (m,) s since the epoch, uniform.
        error_rtn_um_s2: (m, 3) radial / along-track / cross-track error, um/s^2.
        degree, reference_degree: the truncated and the reference degree.
    """

    times_s: np.ndarray
    error_rtn_um_s2: np.ndarray
    degree: int
    reference_degree: int


@dataclass
class KernelFit:
    """Eq. 10 kernel fitted on one axis."""

    axis: str
    scale_um_s2: float
    length_s: float
    mean_um_s2: float
    lags_s: np.ndarray
    autocorrelation: np.ndarray
    fit_max_lag_s: float
    rms_fit_residual: float


@dataclass
class CalibrationResult:
    scenario_name: str
    series: GravityErrorSeries
    fits: list[KernelFit]
    hours: float
    step_s: float
    runtime_s: float

    @property
    def scale_um_s2(self) -> tuple[float, float, float]:
        return tuple(f.scale_um_s2 for f in self.fits)

    @property
    def length_s(self) -> tuple[float, float, float]:
        return tuple(f.length_s for f in self.fits)

    def toml_snippet(self) -> str:
        s = ", ".join(f"{v:.3f}" for v in self.scale_um_s2)
        l = ", ".join(f"{v:.1f}" for v in self.length_s)
        return (
            "[inference]\n"
            f"gravity_degree = {self.series.degree}\n"
            f"gp_scale_um_s2 = [{s}]   # radial, along-track, cross-track (thrust-oed calibrate)\n"
            f"gp_length_s = [{l}]\n"
        )

    def orbital_band_power(self, orbit_frequency_hz: float, segments: int = 4) -> dict:
        """Measured power spectral density of each axis' error near the orbital frequencies
        (Welch, ``segments`` Hann-windowed pieces, band 0.25-3.25 cycles per revolution)
        against the fitted EQ kernel's: the band that moves the trajectory.  A ratio far
        above 1 means the EQ kernel overstates the error there (the along-track axis: use
        ``gp_kernel = "deq"`` with a floor, see :data:`inference.process_noise.KERNELS`)."""
        t = self.series.times_s
        dt = float(t[1] - t[0])
        out = {}
        for k, f in enumerate(self.fits):
            x = self.series.error_rtn_um_s2[:, k] - self.series.error_rtn_um_s2[:, k].mean()
            pieces = np.array_split(x, segments)
            n = min(len(q) for q in pieces)
            w = np.hanning(n)
            P = np.mean([np.abs(np.fft.rfft(q[:n] * w)) ** 2 * dt / np.sum(w**2) for q in pieces], axis=0)
            freq = np.fft.rfftfreq(n, dt)
            band = (freq > 0.25 * orbit_frequency_hz) & (freq < 3.25 * orbit_frequency_hz)
            measured = float(P[band].mean()) if band.any() else float("nan")
            model = f.scale_um_s2**2 * f.length_s * math.sqrt(2 * math.pi)
            out[f.axis] = {"measured_psd_um2_s3": measured, "eq_psd_um2_s3": model,
                           "eq_over_measured": model / measured if measured > 0 else float("inf")}
        return out

    def to_json_dict(self, orbit_frequency_hz: float | None = None) -> dict:
        extra = {} if orbit_frequency_hz is None else {"orbital_band_power": self.orbital_band_power(orbit_frequency_hz)}
        return {
            **extra,
            "scenario": self.scenario_name,
            "degree": self.series.degree,
            "reference_degree": self.series.reference_degree,
            "hours": self.hours,
            "step_s": self.step_s,
            "samples": int(self.series.times_s.size),
            "axes": {
                f.axis: {
                    "scale_um_s2": f.scale_um_s2,
                    "length_s": f.length_s,
                    "mean_um_s2": f.mean_um_s2,
                    "fit_max_lag_s": f.fit_max_lag_s,
                    "rms_fit_residual": f.rms_fit_residual,
                }
                for f in self.fits
            },
            "gp_scale_um_s2": self.scale_um_s2,
            "gp_length_s": self.length_s,
            "seed000_table3": SEED000_TABLE3,
            "toml": self.toml_snippet(),
            "runtime_s": self.runtime_s,
        }


def gravity_error_series(
    scenario: "Scenario",
    *,
    degree: int = 30,
    reference_degree: int = 70,
    hours: float = 6.0,
    step_s: float = 5.0,
    progress: bool = False,
) -> GravityErrorSeries:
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
        :class:`GravityErrorSeries` (error = a_degree - a_reference, um/s^2, RTN).
    """
    import brahe as bh

    from .truth import _init_brahe, brahe_epoch, default_propagation_config, initial_state_gcrf, rtn_basis

    if not 2 <= degree < reference_degree <= 70:
        raise ValueError(f"degree: expected 2 <= degree < reference_degree <= 70, got {degree} and {reference_degree}")
    if hours <= 0 or step_s <= 0:
        raise ValueError("hours and step_s must be positive")
    _init_brahe(scenario.truth.f107, scenario.truth.f107a, scenario.truth.kp)
    epoch = brahe_epoch(scenario.orbit.epoch)
    x0 = initial_state_gcrf(scenario)
    fc = bh.ForceModelConfig(
        gravity=bh.GravityConfiguration(degree=reference_degree, order=reference_degree, model_type=bh.GravityModelType.JGM3)
    )
    sc = scenario.spacecraft
    params = np.array([sc.mass_kg, sc.drag_area_m2, sc.cd, sc.srp_area_m2, sc.cr])
    prop = bh.NumericalOrbitPropagator(epoch, x0, default_propagation_config(), fc, params)
    T = hours * 3600.0
    prop.propagate_to(epoch + T)
    times = np.arange(0.0, T + 1e-9, step_s)
    model = bh.GravityModel.from_model_type(bh.GravityModelType.JGM3)
    err = np.empty((times.size, 3))
    states = np.empty((times.size, 6))
    it = range(times.size)
    if progress:
        from tqdm import tqdm

        it = tqdm(it, desc="gravity error", unit="pt")
    for i in it:
        e = epoch + float(times[i])
        x = x0 if i == 0 else np.asarray(prop.state(e), dtype=float)[:6]
        R = bh.rotation_eci_to_ecef(e)
        a_n = bh.accel_gravity_spherical_harmonics(x[:3], R, model, degree, degree)
        a_ref = bh.accel_gravity_spherical_harmonics(x[:3], R, model, reference_degree, reference_degree)
        err[i] = np.asarray(a_n) - np.asarray(a_ref)
        states[i] = x
    r_hat, t_hat, n_hat = rtn_basis(states[:, :3], states[:, 3:])
    rtn = np.stack([np.sum(err * r_hat, 1), np.sum(err * t_hat, 1), np.sum(err * n_hat, 1)], axis=1) / UM_S2
    return GravityErrorSeries(times, rtn, degree, reference_degree)


def autocorrelation(x: np.ndarray, max_lag: int) -> np.ndarray:
    """Sample autocorrelation (biased estimator, mean removed) at lags 0..max_lag samples.

    Args:
        x: (m,) series.
        max_lag: largest lag, samples.

    Returns:
        (max_lag + 1,) rho[j] = c[j] / c[0], c[j] = (1/m) sum (x_t - mean)(x_{t+j} - mean).
    """
    x = np.asarray(x, dtype=float)
    y = x - x.mean()
    m = y.size
    c = np.array([np.dot(y[: m - j], y[j:]) / m for j in range(max_lag + 1)])
    return c / c[0]


def fit_eq_length(lags_s: np.ndarray, rho: np.ndarray, max_lag_s: float = 60.0) -> tuple[float, float]:
    """Least-squares L of exp(-0.5 (dt/L)^2) (Eq. 10 of seed 000, normalised) to a sample
    autocorrelation over lags <= ``max_lag_s`` (seed 000, Fig. 3).

    Returns:
        (L in s, rms residual of the fit).
    """
    from scipy.optimize import curve_fit

    sel = lags_s <= max_lag_s + 1e-9
    if sel.sum() < 3:
        raise ValueError(f"max_lag_s: {max_lag_s} s leaves fewer than 3 lags to fit")

    def model(t, L):
        return np.exp(-0.5 * (t / L) ** 2)

    below = np.nonzero(rho[sel] < math.exp(-0.5))[0]
    L0 = float(lags_s[sel][below[0]]) if below.size else float(max_lag_s)
    (L,), _ = curve_fit(model, lags_s[sel], rho[sel], p0=[max(L0, 1.0)], bounds=(1e-3, 1e5))
    resid = rho[sel] - model(lags_s[sel], L)
    return float(L), float(np.sqrt(np.mean(resid**2)))


def calibrate_gp(
    scenario: "Scenario",
    *,
    degree: int | None = None,
    reference_degree: int = 70,
    hours: float | None = None,
    step_s: float = 5.0,
    max_lag_s: float = 60.0,
    plot_max_lag_s: float = 600.0,
    progress: bool = False,
) -> CalibrationResult:
    """Fit the per-axis kernels of Eq. 10 of seed 000 to the gravity-truncation error.

    Args:
        scenario: the orbit to calibrate on (seed 000: a nearby orbit suffices).
        degree: inference-model degree; default ``scenario.inference.gravity_degree``.
        reference_degree: the "true" field's degree (70).
        hours: arc length, h; default the maneuver duration.
        step_s: sample interval, s.
        max_lag_s: lags used in the length fit, s (seed 000: about one minute).
        plot_max_lag_s: lags kept for the figure, s.
        progress: tqdm progress bar.

    Returns:
        :class:`CalibrationResult`; ``scale_um_s2`` = per-axis standard deviation,
        ``length_s`` = fitted L.

    Example:
        >>> cal = calibrate_gp(load_scenario("seed000-example"))   # 16 h, 4 s  # doctest: +SKIP
        >>> cal.scale_um_s2, cal.length_s   # measured (7.27, 4.92, 5.34), (29.4, 21.0, 49.9)
    """
    t0 = time.perf_counter()
    degree = scenario.inference.gravity_degree if degree is None else int(degree)
    hours = scenario.maneuver.duration_h if hours is None else float(hours)
    series = gravity_error_series(
        scenario, degree=degree, reference_degree=reference_degree, hours=hours, step_s=step_s, progress=progress
    )
    max_j = int(round(max(plot_max_lag_s, max_lag_s) / step_s))
    max_j = min(max_j, series.times_s.size - 1)
    lags = np.arange(max_j + 1) * step_s
    fits = []
    for k, name in enumerate(AXES):
        x = series.error_rtn_um_s2[:, k]
        rho = autocorrelation(x, max_j)
        L, res = fit_eq_length(lags, rho, max_lag_s)
        fits.append(KernelFit(name, float(np.std(x)), L, float(np.mean(x)), lags, rho, max_lag_s, res))
    return CalibrationResult(scenario.name, series, fits, hours, step_s, time.perf_counter() - t0)


def plot_calibration(cal: CalibrationResult, path: str | Path) -> Path:
    """Sample autocorrelation per axis with the EQ fit (seed 000 Fig. 3) and the error series (Fig. 1)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(12, 6))
    s = cal.series
    for k, f in enumerate(cal.fits):
        ax = axes[0, k]
        ax.plot(f.lags_s, f.autocorrelation, ".", ms=3, label="sample autocorrelation")
        tt = np.linspace(0, f.lags_s[-1], 400)
        ax.plot(tt, np.exp(-0.5 * (tt / f.length_s) ** 2), "-", label=f"EQ fit, L = {f.length_s:.1f} s")
        ax.axvline(f.fit_max_lag_s, color="0.6", ls=":", lw=1)
        ax.set_title(f"{f.axis.replace('_', '-')}: tau = {f.scale_um_s2:.2f} um/s^2")
        ax.set_xlabel("lag [s]")
        ax.set_ylabel("autocorrelation")
        ax.legend(fontsize=7)
        ax2 = axes[1, k]
        sel = s.times_s <= min(s.times_s[-1], 3 * 3600.0)
        ax2.plot(s.times_s[sel] / 3600.0, s.error_rtn_um_s2[sel, k], lw=0.5)
        ax2.set_xlabel("time [h]")
        ax2.set_ylabel(f"{f.axis.replace('_', '-')} error [um/s^2]")
    fig.suptitle(f"{cal.scenario_name}: degree {s.degree} vs {s.reference_degree} gravity error (seed 000 Figs. 1, 3)")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_calibration_outputs(cal: CalibrationResult, out_dir: str | Path, *, figure: bool = True,
                              orbit_frequency_hz: float | None = None) -> dict[str, Path]:
    """Write ``gp_kernel.json`` (and ``gp_kernel.png``) to ``out_dir``."""
    from oed.results import output_dir, write_json

    out = output_dir(out_dir)
    files = {"gp_kernel_json": write_json(out / "gp_kernel.json", cal.to_json_dict(orbit_frequency_hz))}
    if figure:
        files["gp_kernel_png"] = plot_calibration(cal, out / "gp_kernel.png")
    return files


def run_calibrate(args) -> int:
    """Handler of ``thrust-oed calibrate``."""
    from oed.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    cal = calibrate_gp(
        scenario,
        degree=args.degree,
        reference_degree=args.reference_degree,
        hours=args.hours,
        step_s=args.step,
        max_lag_s=args.max_lag,
        progress=True,
    )
    f_orb = scenario.orbit.mean_motion_rad_s / (2 * math.pi)
    files = write_calibration_outputs(cal, args.out, orbit_frequency_hz=f_orb)
    print(f"calibrate {scenario.name}: degree {cal.series.degree} vs {cal.series.reference_degree}, "
          f"{cal.hours:g} h at {cal.step_s:g} s ({cal.series.times_s.size} samples), {cal.runtime_s:.1f} s")
    for f, (ts, tl) in zip(cal.fits, zip(*SEED000_TABLE3.values())):
        print(f"  {f.axis:12s} scale {f.scale_um_s2:6.3f} um/s^2  length {f.length_s:5.1f} s   "
              f"(seed 000 Table 3: {ts:.3f} / {tl:.1f} s)")
    for axis, b in cal.orbital_band_power(f_orb).items():
        print(f"  {axis:12s} near the orbital frequencies the EQ kernel has {b['eq_over_measured']:.1f}x the "
              "measured power")
    print(cal.toml_snippet().rstrip())
    for p in files.values():
        print(f"  wrote {p}")
    return 0
