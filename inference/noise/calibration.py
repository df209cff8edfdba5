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

``error="full"`` calibrates on the *whole* modelling error instead
(:func:`inference.noise.model_error.model_error_series`: gravity truncation, Sun, Moon, SRP and
drag varying around the orbit), the kernel improvement seed 000 leaves as future work.  The
error's spectrum is split at ``(max(bands_cpr) + 1/2)`` cycles per revolution: above, the
short kernel is fitted as before on the high-passed series; below, each band
``[k - 1/2, k + 1/2)`` cpr gets a :class:`inference.noise.kernels.Band` term at ``k`` cpr
carrying the band's measured variance minus the short kernel's.  An axis whose short EQ
kernel puts more than twice the measured power into the lowest band (the along-track
truncation error, a_s = dU/ds, has almost none there) takes the ``"deq"`` short kernel,
whose spectrum vanishes at zero frequency.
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
    "band_variances",
    "short_kernel_band_variance",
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
    error: str = "gravity"
    kinds: tuple = ("eq", "eq", "eq")
    bands: tuple = ()  # scenario-style (frequency_cpr, length_s, (sr, st, sn))
    band_table: list | None = None  # per band and axis: measured and short-kernel variance
    component_summary: dict | None = None
    mean_drag_um_s2: float | None = None

    @property
    def scale_um_s2(self) -> tuple[float, float, float]:
        return tuple(f.scale_um_s2 for f in self.fits)

    @property
    def length_s(self) -> tuple[float, float, float]:
        return tuple(f.length_s for f in self.fits)

    def inference_settings(self) -> dict:
        """The ``[inference]`` keys this calibration sets (TOML-ready values)."""
        d = {"gravity_degree": self.series.degree,
             "gp_scale_um_s2": [round(v, 4) for v in self.scale_um_s2],
             "gp_length_s": [round(v, 2) for v in self.length_s],
             "gp_kernel": list(self.kinds), "gp_floor_um_s2": [0.0, 0.0, 0.0]}
        d["gp_bands"] = [{"frequency_cpr": float(f), "length_s": round(float(L), 1),
                          "scale_um_s2": [round(float(x), 4) for x in sc]} for f, L, sc in self.bands]
        return d

    def toml_snippet(self) -> str:
        s = ", ".join(f"{v:.3f}" for v in self.scale_um_s2)
        l = ", ".join(f"{v:.1f}" for v in self.length_s)
        text = (
            "[inference]\n"
            f"gravity_degree = {self.series.degree}\n"
            f"gp_scale_um_s2 = [{s}]   # radial, along-track, cross-track (thrust-oed calibrate)\n"
            f"gp_length_s = [{l}]\n"
        )
        if self.error == "full":
            text += "gp_kernel = [" + ", ".join(f'"{k}"' for k in self.kinds) + "]\n"
            for f, L, sc in self.bands:
                text += ("\n[[inference.gp_bands]]\n"
                         f"frequency_cpr = {f:g}\nlength_s = {L:.1f}\n"
                         "scale_um_s2 = [" + ", ".join(f"{x:.4f}" for x in sc) + "]\n")
        return text

    def calibrated_scenario(self, scenario: "Scenario") -> dict:
        """``scenario``'s TOML document with this calibration's ``[inference]`` keys."""
        import copy

        d = copy.deepcopy(scenario.raw)
        d["name"] = f"{scenario.name}-calibrated"
        inf = dict(d.get("inference", {}))
        inf.update(self.inference_settings())
        d["inference"] = inf
        return d

    def orbital_band_power(self, orbit_frequency_hz: float, segments: int = 4) -> dict:
        """Measured power spectral density of each axis' error near the orbital frequencies
        (Welch, ``segments`` Hann-windowed pieces, band 0.25-3.25 cycles per revolution)
        against the fitted EQ kernel's: the band that moves the trajectory.  A ratio far
        above 1 means the EQ kernel overstates the error there (the along-track axis: use
        ``gp_kernel = "deq"`` with a floor, see :data:`inference.noise.kernels.KERNELS`)."""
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
        if self.error == "full":
            extra.update({"kinds": list(self.kinds), "bands": self.inference_settings()["gp_bands"],
                          "band_variances": self.band_table, "components": self.component_summary,
                          "mean_drag_um_s2": self.mean_drag_um_s2})
        return {
            **extra,
            "error": self.error,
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

    from inference.noise.model_error import brahe_orbit_samples
    from inference.truth.forces import set_space_weather
    from oed.frames import inertial_to_rsw

    if not 2 <= degree < reference_degree <= 70:
        raise ValueError(f"degree: expected 2 <= degree < reference_degree <= 70, got {degree} and {reference_degree}")
    if hours <= 0 or step_s <= 0:
        raise ValueError("hours and step_s must be positive")
    set_space_weather(scenario.truth.f107, scenario.truth.f107a, scenario.truth.kp)
    fc = bh.ForceModelConfig(
        gravity=bh.GravityConfiguration(degree=reference_degree, order=reference_degree, model_type=bh.GravityModelType.JGM3)
    )
    sc = scenario.spacecraft
    params = np.array([sc.mass_kg, sc.drag_area_m2, sc.cd, sc.srp_area_m2, sc.cr])
    _, times, states, Rot = brahe_orbit_samples(scenario, fc, params, hours, step_s, progress, "gravity error")
    model = bh.GravityModel.from_model_type(bh.GravityModelType.JGM3)
    err = np.array([np.asarray(bh.accel_gravity_spherical_harmonics(x[:3], R, model, degree, degree))
                    - np.asarray(bh.accel_gravity_spherical_harmonics(x[:3], R, model, reference_degree,
                                                                        reference_degree))
                    for x, R in zip(states, Rot)])
    rtn = inertial_to_rsw(states[:, :3], states[:, 3:], err) / UM_S2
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


def fit_deq_length(lags_s: np.ndarray, rho: np.ndarray, max_lag_s: float = 60.0) -> tuple[float, float]:
    """Least-squares L of the derivative-of-EQ correlation (1 - (dt/L)^2) exp(-0.5 (dt/L)^2)
    (:data:`inference.noise.kernels.KERNELS`) over lags <= ``max_lag_s``; (L in s, rms residual)."""
    from scipy.optimize import curve_fit

    sel = lags_s <= max_lag_s + 1e-9
    if sel.sum() < 3:
        raise ValueError(f"max_lag_s: {max_lag_s} s leaves fewer than 3 lags to fit")

    def model(t, L):
        x2 = (t / L) ** 2
        return (1.0 - x2) * np.exp(-0.5 * x2)

    L0, _ = fit_eq_length(lags_s, rho, max_lag_s)
    (L,), _ = curve_fit(model, lags_s[sel], rho[sel], p0=[max(L0, 1.0)], bounds=(1e-3, 1e5))
    return float(L), float(np.sqrt(np.mean((rho[sel] - model(lags_s[sel], L)) ** 2)))


def _band_edges_hz(k: int, f_orb_hz: float) -> tuple[float, float]:
    return max(0.0, (k - 0.5) * f_orb_hz), (k + 0.5) * f_orb_hz


def band_variances(x: np.ndarray, step_s: float, f_orb_hz: float, bands_cpr) -> tuple[np.ndarray, np.ndarray]:
    """Variance of a uniformly sampled series in the bands ``[k - 1/2, k + 1/2)`` cycles per
    revolution (the lowest from 0, with the series mean), from its Hann-windowed
    periodogram, and the series with every frequency below the highest band's upper edge
    removed (for the short kernel's fit).

    The window matters: the series does not repeat over the arc, and a plain periodogram
    leaks the strong once-per-revolution drag line into the lowest band (its ends jump).
    With a Hann window over a 16 h arc (10 revolutions, 0.1 cpr resolution) a line half a
    band away leaks below -30 dB.

    Returns:
        ``(variances (len(bands_cpr),), high_passed (m,))``; the periodogram is
        normalised so that its sum is the series' mean square.
    """
    x = np.asarray(x, dtype=float)
    m = x.size
    w = np.hanning(m + 2)[1:-1]  # no zero end points
    f = np.fft.rfftfreq(m, step_s)
    p = 2.0 * np.abs(np.fft.rfft(x * w)) ** 2 / (m * np.sum(w**2))
    p[0] /= 2.0
    if m % 2 == 0:
        p[-1] /= 2.0
    X = np.fft.rfft(x)
    v = []
    for k in bands_cpr:
        lo, hi = _band_edges_hz(int(k), f_orb_hz)
        v.append(float(p[(f >= lo) & (f < hi)].sum()))
    top = _band_edges_hz(int(max(bands_cpr)), f_orb_hz)[1]
    Xh = X.copy()
    Xh[f < top] = 0.0
    return np.array(v), np.fft.irfft(Xh, m)


def short_kernel_band_variance(kind: str, scale_um_s2: float, length_s: float, lo_hz: float, hi_hz: float) -> float:
    """Variance a short kernel (``"eq"`` or ``"deq"``) puts in ``lo <= |f| < hi``:
    ``2 int S(f) df`` with ``S_eq = tau^2 L sqrt(2 pi) exp(-2 pi^2 f^2 L^2)`` and
    ``S_deq = (2 pi f L)^2 S_eq``."""
    f = np.linspace(lo_hz, hi_hz, 401)
    S = scale_um_s2**2 * length_s * math.sqrt(2 * math.pi) * np.exp(-2 * math.pi**2 * f**2 * length_s**2)
    if kind == "deq":
        S = S * (2 * math.pi * f * length_s) ** 2
    return float(2.0 * np.trapezoid(S, f))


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
    error: str = "gravity",
    bands_cpr=(0, 1, 2, 3),
    band_length_orbits: float = 1.0,
    kinds: str | tuple = ("deq", "deq", "deq"),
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

        error: ``"gravity"`` (seed 000: truncation error only, EQ kernels, no bands) or
            ``"full"`` (the whole model error of :mod:`inference.noise.model_error`, short
            kernels fitted above the bands and :class:`~inference.noise.kernels.Band`
            terms at ``bands_cpr`` cycles per revolution, see the module docstring).
        bands_cpr: ``"full"``: band centres, cycles per revolution (distinct integers >= 0).
        band_length_orbits: ``"full"``: length of every band's envelope, orbital periods
            (spectral width 1 / (2 pi length), 0.16 cpr for one period).
        kinds: ``"full"``: the short kernel per axis, three of ``"eq"``/``"deq"`` (default
            ``"deq"``: no power in the bands, so the spectrum below the top band is the
            bands' alone), or ``"auto"`` (``"deq"`` only where an EQ kernel would put more
            than twice the measured power in the lowest band).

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
    if error not in ("gravity", "full"):
        raise ValueError(f"error: expected 'gravity' or 'full', got {error!r}")
    if error == "full":
        return _calibrate_full(scenario, degree, reference_degree, hours, step_s, max_lag_s, plot_max_lag_s,
                               progress, bands_cpr, band_length_orbits, kinds, t0)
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


def _calibrate_full(scenario, degree, reference_degree, hours, step_s, max_lag_s, plot_max_lag_s, progress,
                    bands_cpr, band_length_orbits, kinds, t0) -> CalibrationResult:
    from inference.noise.model_error import model_error_series

    bands_cpr = [int(k) for k in bands_cpr]
    if not bands_cpr or len(set(bands_cpr)) != len(bands_cpr) or min(bands_cpr) < 0:
        raise ValueError(f"bands_cpr: expected distinct integers >= 0, got {bands_cpr}")
    if not band_length_orbits > 0:
        raise ValueError(f"band_length_orbits: expected a positive number, got {band_length_orbits!r}")
    if kinds != "auto":
        kinds = tuple(kinds)
        if len(kinds) != 3 or any(k not in ("eq", "deq") for k in kinds):
            raise ValueError(f"kinds: expected 'auto' or three of 'eq', 'deq', got {kinds!r}")
    me = model_error_series(scenario, degree=degree, reference_degree=reference_degree, hours=hours,
                            step_s=step_s, progress=progress)
    total = me.total_rtn_um_s2
    f_orb = scenario.orbit.mean_motion_rad_s / (2 * math.pi)
    P = 1.0 / f_orb
    max_j = min(int(round(max(plot_max_lag_s, max_lag_s) / step_s)), total.shape[0] - 1)
    lags = np.arange(max_j + 1) * step_s
    fits, chosen, table = [], [], []
    band_var = np.zeros((len(bands_cpr), 3))
    for a, name in enumerate(AXES):
        v, high = band_variances(total[:, a], step_s, f_orb, bands_cpr)
        rho = autocorrelation(high, max_j)
        tau = float(np.std(high))
        L_eq, res_eq = fit_eq_length(lags, rho, max_lag_s)
        kind = kinds[a] if kinds != "auto" else "eq"
        lowest = int(np.argmin(bands_cpr))
        lo, hi = _band_edges_hz(bands_cpr[lowest], f_orb)
        if kinds == "auto" and short_kernel_band_variance("eq", tau, L_eq, lo, hi) > 2.0 * v[lowest]:
            kind = "deq"
        L, res = (L_eq, res_eq) if kind == "eq" else fit_deq_length(lags, rho, max_lag_s)
        chosen.append(kind)
        fits.append(KernelFit(name, tau, L, float(np.mean(total[:, a])), lags, autocorrelation(total[:, a], max_j),
                              max_lag_s, res))
        for i, k in enumerate(bands_cpr):
            lo, hi = _band_edges_hz(k, f_orb)
            short = short_kernel_band_variance(kind, tau, L, lo, hi)
            band_var[i, a] = max(0.0, v[i] - short)
            table.append({"axis": name, "frequency_cpr": k, "measured_um2_s4": float(v[i]),
                          "short_kernel_um2_s4": short, "band_um2_s4": float(band_var[i, a])})
    bands = tuple((float(k), band_length_orbits * P, tuple(float(math.sqrt(x)) for x in band_var[i]))
                  for i, k in enumerate(bands_cpr) if np.any(band_var[i] > 0))
    series = GravityErrorSeries(me.times_s, total, me.degree, me.reference_degree)
    return CalibrationResult(scenario.name, series, fits, hours, step_s, time.perf_counter() - t0, error="full",
                             kinds=tuple(chosen), bands=bands, band_table=table, component_summary=me.summary(),
                             mean_drag_um_s2=me.mean_drag_um_s2)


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
                              orbit_frequency_hz: float | None = None, scenario: "Scenario | None" = None
                              ) -> dict[str, Path]:
    """Write ``gp_kernel.json`` (and ``gp_kernel.png``) to ``out_dir``; with ``scenario``,
    also ``scenario_calibrated.toml``, the scenario with the fitted ``[inference]`` kernel
    (ready for ``infer``, ``montecarlo`` and the others)."""
    import tomli_w

    from oed.results import output_dir, write_json

    out = output_dir(out_dir)
    files = {"gp_kernel_json": write_json(out / "gp_kernel.json", cal.to_json_dict(orbit_frequency_hz))}
    if scenario is not None:
        path = out / "scenario_calibrated.toml"
        path.write_text(tomli_w.dumps(cal.calibrated_scenario(scenario)))
        files["scenario_toml"] = path
    if figure:
        files["gp_kernel_png"] = plot_calibration(cal, out / "gp_kernel.png")
    return files
