"""``thrust-oed calibrate``: fit the Gaussian-process modelling-error kernels of a scenario
(seed 000, Sections 5-6).

A nearby orbit (the scenario's) is sampled with brahe (:mod:`inference.truth.model_error`):
``error="gravity"`` the gravity-truncation error of seed 000 (degree N, default 30, against
degree 70; Fig. 1), ``error="full"`` the whole truth-minus-model error (gravity truncation,
Sun, Moon, SRP and drag varying around the orbit).  The per-axis kernels of Eq. 10 of seed
000 (and, with ``"full"``, the low-frequency band terms) are fitted to it by
:mod:`inference.noise.calibration`; :func:`write_calibration_outputs` writes
``gp_kernel.json``, the calibrated scenario and the figure of the fitted series with the
kernel in use (:mod:`inference.workflows.calibration_figure`).
"""

from __future__ import annotations

import copy
import math
import time
from pathlib import Path

import numpy as np

from inference.noise.band_fit import (
    check_full_options,
    fit_full_kernels,
    slow_drag_band,
)
from inference.noise.calibration import (
    CalibrationResult,
    ErrorSeries,
    fit_gravity_kernels,
)
from inference.noise.empirical import ErrorArcs
from inference.truth.model_error import gravity_error_series, model_error_series
from inference.workflows.calibration_figure import plot_calibration
from oed.results import output_dir, write_json
from oed.scenario import Scenario, scenario_from_dict

__all__ = ["calibrate_gp", "write_calibration_outputs"]


def calibrate_gp(
    scenario: Scenario,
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
    arcs: int = 1,
    slow_drag_hours: float | None = None,
    band_centres: str = "integer",
    band_shapes: str = "fitted",
    mean_bins: str = "skip",
    error_arcs: bool = False,
    shift_hours: float | None = None,
) -> CalibrationResult:
    """Fit the per-axis kernels of Eq. 10 of seed 000 to the modelling error along the orbit.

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
            ``"full"`` (the whole model error, short kernels fitted above the bands and
            :class:`~inference.noise.kernels.Band` terms at ``bands_cpr`` cycles per
            revolution, :func:`inference.noise.band_fit.fit_full_kernels`).
        bands_cpr: ``"full"``: band centres, cycles per revolution (distinct integers >= 0).
        band_length_orbits: ``"full"``: length of every band's envelope, orbital periods
            (spectral width 1 / (2 pi length), 0.16 cpr for one period).
        kinds: ``"full"``: the short kernel per axis, three of ``"eq"``/``"deq"`` (default
            ``"deq"``: no power in the bands, so the spectrum below the top band is the
            bands' alone), or ``"auto"`` (``"deq"`` only where an EQ kernel would put more
            than twice the measured power in the lowest band).
        arcs: ``"full"``: the band powers are averaged over this many arcs of the orbit,
            the scenario's and ``arcs - 1`` more at RAAN spaced evenly around 360 deg
            (other Sun geometry and ground track; see
            :func:`inference.noise.band_fit.fit_full_kernels`).
        slow_drag_hours: ``"full"``: add an along-track 0 cpr band of this envelope length
            (h) carrying the drag error's power below 1/2 cpr (averaged over the arcs),
            taken out of the 0 cpr band's along-track power
            (:func:`inference.noise.band_fit.slow_drag_band`).
        band_centres: ``"full"``: ``"integer"`` (default: every band term at ``k`` cpr) or
            ``"centroid"`` (each band term of each axis at the power centroid of its band), see
            :func:`inference.noise.band_fit.fit_full_kernels`.
        band_shapes: ``"full"``: ``"fitted"`` (default: each band's power split between a
            narrow line, the envelope line and a flat floor, fitted to the periodogram;
            :mod:`inference.noise.band_shapes`) or ``"line"`` (one envelope line per band).
        mean_bins: ``"full"`` with fitted shapes: ``"skip"`` (default) or ``"model"``, the
            along-track periodogram's two lowest bins fitted with the demeaned process's
            expected periodogram (:func:`inference.noise.band_fit.fit_full_kernels`).
        error_arcs: ``"full"``: also keep the whole model error of the ``arcs`` arcs over the arc
            plus the longer of the arc and a day (:class:`inference.noise.empirical.ErrorArcs`,
            the empirical covariance of ``kernel = "empirical"``: every window of the arc's
            length, shifted over at least a day of orbit phase and ground track).
        shift_hours: with ``error_arcs``, the span of the windows' shifts, h (default the longer
            of the arc and a day); a long arc calibrated on one chunk shifts its windows over
            more days (:data:`inference.noise.empirical.CHAIN_SHIFT_H`).

    Returns:
        :class:`~inference.noise.calibration.CalibrationResult`; ``scale_um_s2`` = per-axis
        standard deviation, ``length_s`` = fitted L.

    Example:
        >>> from oed.scenario import load_scenario
        >>> cal = calibrate_gp(load_scenario("seed000-example"))   # 16 h, 5 s  # doctest: +SKIP
        >>> cal.scale_um_s2, cal.length_s   # measured (7.27, 4.92, 5.34), (29.4, 21.0, 49.9)  # doctest: +SKIP
    """
    t0 = time.perf_counter()
    degree = scenario.inference.gravity_degree if degree is None else int(degree)
    hours = scenario.maneuver.duration_h if hours is None else float(hours)
    if error not in ("gravity", "full"):
        raise ValueError(f"error: expected 'gravity' or 'full', got {error!r}")
    if error == "gravity":
        series = gravity_error_series(scenario, degree=degree, reference_degree=reference_degree, hours=hours,
                                      step_s=step_s, progress=progress)
        fits = fit_gravity_kernels(series, step_s, max_lag_s, plot_max_lag_s)
        return CalibrationResult(scenario.name, series, fits, hours, step_s, time.perf_counter() - t0)
    bands_cpr, band_length_orbits, kinds = check_full_options(bands_cpr, band_length_orbits, kinds)
    if not (isinstance(arcs, int) and arcs >= 1):
        raise ValueError(f"arcs: expected a positive integer, got {arcs!r}")
    if slow_drag_hours is not None and not slow_drag_hours > 0:
        raise ValueError(f"slow_drag_hours: expected a positive length in hours, got {slow_drag_hours:g}")
    if not isinstance(error_arcs, bool):
        raise ValueError(f"error_arcs: expected True or False, got {error_arcs!r}")
    me = model_error_series(scenario, degree=degree, reference_degree=reference_degree, hours=hours,
                            step_s=step_s, progress=progress)
    others, drag_along = [], [me.components_rsw_um_s2["drag"][:, 1]] if "drag" in me.components_rsw_um_s2 else []
    for k in range(1, arcs):
        o = model_error_series(_at_raan(scenario, k, arcs), degree=degree, reference_degree=reference_degree,
                               hours=hours, step_s=step_s, progress=progress)
        others.append(ErrorSeries(o.times_s, o.total_rsw_um_s2, o.degree, o.reference_degree))
        if drag_along:
            drag_along.append(o.components_rsw_um_s2["drag"][:, 1])
    series = ErrorSeries(me.times_s, me.total_rsw_um_s2, me.degree, me.reference_degree)
    f_orb = scenario.orbit.mean_motion_rad_s / (2 * math.pi)
    fits, bands, table = fit_full_kernels(series, step_s, f_orb, bands_cpr=bands_cpr,
                                          band_length_orbits=band_length_orbits, kinds=kinds, max_lag_s=max_lag_s,
                                          plot_max_lag_s=plot_max_lag_s, other_arcs=others,
                                          absorbed_mean_axes=(1,) if scenario.maneuver.estimate_drag else (),
                                          band_centres=band_centres, band_shapes=band_shapes,
                                          mean_bins=mean_bins)
    if slow_drag_hours is not None and drag_along:
        bands = slow_drag_band(bands, drag_along, step_s, f_orb, slow_drag_hours * 3600.0)
    if shift_hours is not None and not shift_hours > 0:
        raise ValueError(f"shift_hours: expected a positive span in hours, got {shift_hours!r}")
    windows = (_error_arcs(scenario, arcs, degree, reference_degree, hours, step_s, progress,
                           max(hours, ERROR_SHIFT_H) if shift_hours is None else shift_hours)
               if error_arcs else None)
    return CalibrationResult(scenario.name, series, fits, hours, step_s, time.perf_counter() - t0, error="full",
                             bands=bands, band_table=table, component_summary=me.summary(),
                             mean_drag_um_s2=me.mean_drag_um_s2, error_arcs=windows)


ERROR_SHIFT_H = 24.0
"""Least span of the windows' shifts of the empirical covariance, h (a day of ground track)."""


def _error_arcs(scenario: Scenario, arcs: int, degree: int, reference_degree: int, window_h: float, step_s: float,
                progress: bool, shift_h: float) -> ErrorArcs:
    """The whole model error of ``arcs`` arcs (RAAN as the calibration's) of the window ``window_h``
    plus the span of its shifts, ``shift_h``."""
    hours = window_h + shift_h
    series, raans = [], []
    for k in range(arcs):
        other = _at_raan(scenario, k, arcs)
        o = model_error_series(other, degree=degree, reference_degree=reference_degree, hours=hours, step_s=step_s,
                               progress=progress)
        series.append(o.total_rsw_um_s2)
        raans.append(other.orbit.raan_deg)
    return ErrorArcs(np.stack(series), step_s, tuple(raans), window_s=window_h * 3600.0)


def _at_raan(scenario: Scenario, k: int, arcs: int) -> Scenario:
    """The scenario at the ``k``-th of ``arcs`` RAAN spaced evenly around 360 deg from its own."""
    if k == 0:
        return scenario
    raan = (scenario.orbit.raan_deg + 360.0 * k / arcs) % 360.0
    doc = copy.deepcopy(scenario.raw)
    doc["orbit"]["raan_deg"] = raan
    return scenario_from_dict(doc, source=f"{scenario.name} at RAAN {raan:g} deg")


def write_calibration_outputs(cal: CalibrationResult, out_dir: str | Path, *, figure: bool = True,
                              orbit_frequency_hz: float | None = None, scenario: Scenario | None = None
                              ) -> dict[str, Path]:
    """Write ``gp_kernel.json`` (and ``gp_kernel.png``) to ``out_dir``; with ``scenario``,
    also ``scenario_calibrated.toml``, the scenario with the fitted ``[inference]`` kernel
    (ready for ``infer``, ``montecarlo`` and the others).

    Args:
        cal: the calibration.
        out_dir: output directory (created).
        figure: also write the figure (needs ``scenario``: it draws the calibrated
            scenario's kernels, :func:`inference.workflows.calibration_figure.plot_calibration`).
        orbit_frequency_hz: adds the orbital-band power comparison to the JSON, Hz.
        scenario: the calibrated scenario to write with the fitted kernel.

    Returns:
        ``{"gp_kernel_json": path, ["scenario_toml": path,] ["gp_kernel_png": path]}``.
    """
    import tomli_w

    if figure and scenario is None:
        raise ValueError("scenario: the figure draws the calibrated scenario's kernels; pass the scenario "
                         "(or figure=False)")
    out = output_dir(out_dir)
    files = {"gp_kernel_json": write_json(out / "gp_kernel.json", cal.to_json_dict(orbit_frequency_hz))}
    if scenario is not None:
        path = out / "scenario_calibrated.toml"
        path.write_text(tomli_w.dumps(cal.calibrated_scenario(scenario)))
        files["scenario_toml"] = path
    if figure:
        files["gp_kernel_png"] = plot_calibration(cal, scenario, out / "gp_kernel.png")
    return files
