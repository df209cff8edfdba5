"""Statistics of a modelling-error series for the Gaussian-process calibration (seed 000,
Sections 5-6): the sample autocorrelation, the least-squares kernel length, the band
variances of a series, the per-axis fits, and the :class:`CalibrationResult` with its
``[inference]`` TOML and its JSON document.  The series themselves (brahe along the orbit)
come from :mod:`inference.truth.model_error`; :mod:`inference.workflows.calibrate` runs
the whole calibration.

``error="gravity"`` (seed 000): per axis the scale tau of Eq. 10 is the standard deviation
of the gravity-truncation error (seed 000 Fig. 2) and the length L the least-squares fit
of the exponentiated quadratic exp(-0.5 (dt/L)^2) to the sample autocorrelation over lags
up to ~1 min (seed 000 Fig. 3: the EQ kernel represents the autocorrelation only at short
lags).  Seed 000 Table 3 (GMAT): 6.780 / 26.8 s, 4.763 / 20.7 s, 4.788 / 42.4 s (R, T, N).

``error="full"`` (the whole modelling error, the kernel improvement seed 000 leaves as
future work): the error's spectrum is split at ``(max(bands_cpr) + 1/2)`` cycles per
revolution: above, the short kernel is fitted as before on the high-passed series; below,
each band ``[k - 1/2, k + 1/2)`` cpr gets a :class:`inference.noise.kernels.Band` term at
``k`` cpr carrying the band's measured variance minus the short kernel's
(:meth:`inference.noise.kernels.AxisKernel.band_variance`).  With ``kinds="auto"`` an
axis whose short EQ kernel puts more than twice the measured power into the lowest band
(the along-track truncation error, a_s = dU/ds, has almost none there) takes the ``"deq"``
short kernel, whose spectrum vanishes at zero frequency.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from inference.noise.kernels import KERNELS, AxisKernel
from oed.scenario import document_with_kernel

if TYPE_CHECKING:  # pragma: no cover
    from oed.scenario import Scenario

__all__ = ["AXES", "SEED000_TABLE3", "ErrorSeries", "KernelFit", "CalibrationResult", "autocorrelation", "fit_length", "fit_gravity_kernels",
           "running_mean"]

AXES = ("radial", "along_track", "cross_track")
SEED000_TABLE3 = {"scale_um_s2": (6.780, 4.763, 4.788), "length_s": (26.8, 20.7, 42.4)}


@dataclass
class ErrorSeries:
    """Modelling error along an orbit (the gravity-truncation error a_N - a_ref, or with
    ``error="full"`` the whole truth-minus-model error).

    Attributes:
        times_s: (m,) s since the epoch, uniform.
        error_rsw_um_s2: (m, 3) radial / along-track / cross-track error, um/s^2.
        degree, reference_degree: the truncated and the reference degree.
    """

    times_s: np.ndarray
    error_rsw_um_s2: np.ndarray
    degree: int
    reference_degree: int


@dataclass
class KernelFit:
    """The short kernel (Eq. 10 of seed 000, or deq) fitted on one axis."""

    axis: str
    scale_um_s2: float
    length_s: float
    mean_um_s2: float
    lags_s: np.ndarray
    autocorrelation: np.ndarray
    fit_max_lag_s: float
    rms_fit_residual: float
    kind: str = "eq"

    @property
    def kernel(self) -> AxisKernel:
        """The fitted short kernel."""
        return AxisKernel(self.kind, self.scale_um_s2, self.length_s)


@dataclass
class CalibrationResult:
    """A calibration of the three axis kernels (see :mod:`inference.workflows.calibrate`):
    the series it was fitted on, the per-axis fits, the band terms (``error="full"``) and
    the arc; :meth:`toml_snippet`, :meth:`calibrated_scenario` and :meth:`to_json_dict`
    give the ``[inference]`` settings and the ``gp_kernel.json`` document."""

    scenario_name: str
    series: ErrorSeries
    fits: list[KernelFit]
    hours: float
    step_s: float
    runtime_s: float
    error: str = "gravity"
    bands: tuple = ()  # scenario-style (frequency_cpr, length_s, (sr, st, sn))
    band_table: list | None = None  # per band and axis: measured and short-kernel variance
    component_summary: dict | None = None
    mean_drag_um_s2: float | None = None
    error_arcs: object = None  # inference.noise.empirical.ErrorArcs (calibrate_gp(error_arcs=True)), or None
    raan_deg: tuple = ()  # RAAN of the arcs the fit read (error="full" with arcs > 1: several), deg

    @property
    def scale_um_s2(self) -> tuple[float, float, float]:
        return tuple(f.scale_um_s2 for f in self.fits)

    @property
    def length_s(self) -> tuple[float, float, float]:
        return tuple(f.length_s for f in self.fits)

    @property
    def kinds(self) -> tuple[str, str, str]:
        return tuple(f.kind for f in self.fits)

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
        """``scenario``'s TOML document with this calibration's fitted ``[inference]`` keys
        (``thrust-oed calibrate --scenario-kernel fitted``; the kernel holds on the orbit and arc
        of :meth:`fitted_on`)."""
        d = document_with_kernel(scenario.raw, self.inference_settings())
        d["name"] = f"{scenario.name}-calibrated"
        return d

    def fitted_on(self, scenario: "Scenario") -> dict:
        """Where the fitted kernel holds: the orbit (epoch and elements) of ``scenario``, the
        calibration ran on, the arc (h from the epoch), the sample step and the RAAN of the arcs
        read.  Off that orbit and arc its error bar is not calibrated."""
        o = scenario.orbit
        return {"scenario": scenario.name, "epoch": o.epoch.isoformat(),
                "semi_major_axis_km": o.semi_major_axis_m / 1e3, "eccentricity": o.eccentricity,
                "inclination_deg": o.inclination_deg, "raan_deg": o.raan_deg, "arg_perigee_deg": o.arg_perigee_deg,
                "arc_h": [0.0, float(self.hours)], "step_s": float(self.step_s),
                "arcs_raan_deg": [float(r) for r in (self.raan_deg or (o.raan_deg,))]}

    def fitted_on_text(self, scenario: "Scenario") -> str:
        """:meth:`fitted_on` in words, one sentence."""
        d = self.fitted_on(scenario)
        arcs = d["arcs_raan_deg"]
        over = (f"; band powers over {len(arcs)} arcs at RAAN {', '.join(f'{r:g}' for r in arcs)} deg"
                if len(arcs) > 1 else "")
        return (f"fitted on the orbit of '{d['scenario']}' (epoch {d['epoch']}, a {d['semi_major_axis_km']:.1f} km, "
                f"e {d['eccentricity']:.4g}, i {d['inclination_deg']:g} deg, RAAN {d['raan_deg']:g} deg) over the arc "
                f"{d['arc_h'][0]:g}-{d['arc_h'][1]:g} h from the epoch at {d['step_s']:g} s{over}")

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
            x = self.series.error_rsw_um_s2[:, k] - self.series.error_rsw_um_s2[:, k].mean()
            pieces = np.array_split(x, segments)
            n = min(len(q) for q in pieces)
            w = np.hanning(n)
            P = np.mean([np.abs(np.fft.rfft(q[:n] * w)) ** 2 * dt / np.sum(w**2) for q in pieces], axis=0)
            freq = np.fft.rfftfreq(n, dt)
            band = (freq > 0.25 * orbit_frequency_hz) & (freq < 3.25 * orbit_frequency_hz)
            measured = float(P[band].mean()) if band.any() else float("nan")
            model = float(AxisKernel("eq", f.scale_um_s2, f.length_s).spectral_density(0.0))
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


def running_mean(y: np.ndarray, window: int) -> np.ndarray:
    """Means of every ``window`` consecutive samples of ``y``: ``(len(y) - window + 1,)`` (a
    one-revolution window nulls every whole number of cycles per revolution)."""
    c = np.concatenate([[0.0], np.cumsum(np.asarray(y, dtype=float))])
    return (c[window:] - c[:-window]) / window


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


def fit_length(lags_s: np.ndarray, rho: np.ndarray, max_lag_s: float = 60.0, kind: str = "eq") -> tuple[float, float]:
    """Least-squares length L of the normalised ``kind`` kernel
    (:meth:`inference.noise.kernels.AxisKernel.correlation`: exp(-0.5 (dt/L)^2) for Eq. 10
    of seed 000, (1 - (dt/L)^2) exp(-0.5 (dt/L)^2) for deq) to a sample autocorrelation over
    lags <= ``max_lag_s`` (seed 000, Fig. 3).  The EQ fit starts from the first lag where
    rho < exp(-1/2); the deq fit from the EQ fit.

    Args:
        lags_s: (n,) lags, s.
        rho: (n,) sample autocorrelation at ``lags_s``.
        max_lag_s: largest lag fitted, s.
        kind: one of :data:`inference.noise.kernels.KERNELS`.

    Returns:
        (L in s, rms residual of the fit).
    """
    from scipy.optimize import curve_fit

    if kind not in KERNELS:
        raise ValueError(f"kind: expected one of {', '.join(KERNELS)}, got {kind!r}")
    sel = lags_s <= max_lag_s + 1e-9
    if sel.sum() < 3:
        raise ValueError(f"max_lag_s: {max_lag_s:g} s leaves fewer than 3 lags to fit")

    def model(t, L):
        return AxisKernel(kind, 1.0, L).correlation(t)

    if kind == "eq":
        below = np.nonzero(rho[sel] < math.exp(-0.5))[0]
        L0 = float(lags_s[sel][below[0]]) if below.size else float(max_lag_s)
    else:
        L0, _ = fit_length(lags_s, rho, max_lag_s, "eq")
    (L,), _ = curve_fit(model, lags_s[sel], rho[sel], p0=[max(L0, 1.0)], bounds=(1e-3, 1e5))
    resid = rho[sel] - model(lags_s[sel], L)
    return float(L), float(np.sqrt(np.mean(resid**2)))


def _lags(step_s: float, n: int, max_lag_s: float, plot_max_lag_s: float) -> np.ndarray:
    """Lags kept in a fit (those of the figure included), s: at most the series' length."""
    max_j = min(int(round(max(plot_max_lag_s, max_lag_s) / step_s)), n - 1)
    return np.arange(max_j + 1) * step_s


def fit_gravity_kernels(series: ErrorSeries, step_s: float, max_lag_s: float = 60.0,
                        plot_max_lag_s: float = 600.0) -> list[KernelFit]:
    """Seed 000's calibration of one series: per axis tau = standard deviation, L = the
    least-squares EQ length (:func:`fit_length`) over lags <= ``max_lag_s``.

    Args:
        series: the error series (uniform, ``step_s`` apart).
        step_s: sampling interval, s.
        max_lag_s: lags used in the length fit, s.
        plot_max_lag_s: lags of the autocorrelation kept for the figure, s.

    Returns:
        three :class:`KernelFit` (radial, along-track, cross-track), kind ``"eq"``.
    """
    lags = _lags(step_s, series.times_s.size, max_lag_s, plot_max_lag_s)
    fits = []
    for k, name in enumerate(AXES):
        x = series.error_rsw_um_s2[:, k]
        rho = autocorrelation(x, lags.size - 1)
        L, res = fit_length(lags, rho, max_lag_s)
        fits.append(KernelFit(name, float(np.std(x)), L, float(np.mean(x)), lags, rho, max_lag_s, res))
    return fits
