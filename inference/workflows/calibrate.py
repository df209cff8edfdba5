"""``thrust-oed calibrate``: fit the Gaussian-process modelling-error kernels of a scenario
(seed 000, Sections 5-6).

A nearby orbit (the scenario's) is sampled with brahe (:mod:`inference.truth.model_error`):
``error="gravity"`` the gravity-truncation error of seed 000 (degree N, default 30, against
degree 70; Fig. 1), ``error="full"`` the whole truth-minus-model error (gravity truncation,
Sun, Moon, SRP and drag varying around the orbit).  The per-axis kernels of Eq. 10 of seed
000 (and, with ``"full"``, the low-frequency band terms) are fitted to it by
:mod:`inference.noise.calibration`; :func:`write_calibration_outputs` writes
``gp_kernel.json``, the calibrated scenario and the figure of the fitted series with the
fitted kernel (:mod:`inference.workflows.calibration_figure`).

The calibrated scenario (``scenario_calibrated.toml``) carries by default the empirical
covariance of the orbit's calibration arcs (``kernel = "empirical"``, :func:`empirical_scenario`):
off seed 000's orbit the fitted kernel does not give a calibrated error bar even on the orbit it
was fitted to (350 km sun-synchronous, 60 RAAN samples: normalised thrust error mean -0.64, std
1.14, against -0.06 / 0.95 with the empirical covariance).  ``scenario_kernel="fitted"`` writes the
fitted kernel instead, with the orbit and arc it was fitted on in the file's comments and in
``gp_kernel.json``.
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

__all__ = ["SCENARIO_KERNELS", "calibrate_gp", "empirical_scenario", "write_calibration_outputs"]

SCENARIO_KERNELS = ("empirical", "fitted")
"""What ``scenario_calibrated.toml`` carries (``thrust-oed calibrate --scenario-kernel``):
``"empirical"`` (default), ``kernel = "empirical"``, the covariance of the orbit's own calibration
arcs, computed and cached as that key does (:func:`inference.workflows.auto_kernel.resolve_kernel`),
calibrated across the orbit's RAAN; ``"fitted"``, the kernel fitted by the run, which holds on the
orbit and arc it was fitted on (:meth:`~inference.noise.calibration.CalibrationResult.fitted_on`)."""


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
                             mean_drag_um_s2=me.mean_drag_um_s2, error_arcs=windows,
                             raan_deg=tuple(_at_raan(scenario, k, arcs).orbit.raan_deg for k in range(arcs)))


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


def empirical_scenario(scenario: Scenario, degree: int | None = None, *, progress: bool = False
                       ) -> tuple[dict, dict]:
    """``scenario``'s TOML document with the empirical modelling-error covariance (``kernel =
    "empirical"``, no ``gp_*`` key, ``gravity_degree`` ``degree``), and that covariance resolved
    now: calibrated on the orbit's arcs and cached, or read from the cache
    (:func:`inference.workflows.auto_kernel.resolve_kernel`), so the written scenario's first
    command finds it there.

    Returns:
        ``(document, record)``: the TOML document (named ``<name>-calibrated``) and the
        :func:`~inference.workflows.auto_kernel.resolve_kernel` record with ``"calibration"``,
        the calibration's settings (arcs, hours, shift).
    """
    from inference.workflows.auto_kernel import kernel_inputs, resolve_kernel
    from oed.scenario import GP_KEYS

    doc = copy.deepcopy(scenario.raw)
    inf = {k: v for k, v in doc.get("inference", {}).items() if k not in GP_KEYS and k != "kernel"}
    inf["kernel"] = "empirical"
    if degree is not None:
        inf["gravity_degree"] = int(degree)
    doc["inference"] = inf
    doc["name"] = f"{scenario.name}-calibrated"
    emp = scenario_from_dict(doc, source=scenario.source)
    _, record = resolve_kernel(emp, progress=progress)
    record = {**record, "calibration": kernel_inputs(emp, {"error_arcs": True})["calibration"]}
    return doc, record


def _empirical_header(scenario: Scenario, record: dict) -> str:
    c = record["calibration"]
    shift = max(c["hours"], ERROR_SHIFT_H) if c.get("shift_hours") is None else c["shift_hours"]
    raans = ", ".join(f"{(scenario.orbit.raan_deg + 360.0 * k / c['arcs']) % 360.0:g}" for k in range(c["arcs"]))
    return (f"# thrust-oed calibrate: '{scenario.name}' with the empirical modelling-error covariance\n"
            f"# (kernel = \"empirical\"): the model error of this orbit's own calibration arcs, {c['arcs']} arcs at\n"
            f"# RAAN {raans} deg, each the {c['hours']:g} h arc plus {shift:g} h of window shifts, cached as\n"
            f"# {record['path']} (hash {record['hash']}; recomputed from this file when the\n"
            "# cache is missing).  The kernel this run fitted is in gp_kernel.json (--scenario-kernel fitted\n"
            "# writes it here instead; it holds only on the orbit and arc it was fitted on).\n")


def _fitted_header(cal: CalibrationResult, scenario: Scenario) -> str:
    import textwrap

    text = (f"thrust-oed calibrate --scenario-kernel fitted: the modelling-error kernel "
            f"{cal.fitted_on_text(scenario)}. It holds on that orbit and arc; off them its error bar is not "
            "calibrated (the default, --scenario-kernel empirical, writes kernel = \"empirical\", calibrated "
            "across the orbit's RAAN).")
    return "".join(f"# {line}\n" for line in textwrap.wrap(text, 96))


def write_calibration_outputs(cal: CalibrationResult, out_dir: str | Path, *, figure: bool = True,
                              orbit_frequency_hz: float | None = None, scenario: Scenario | None = None,
                              scenario_kernel: str = "empirical", progress: bool = False) -> dict:
    """Write ``gp_kernel.json`` (and ``gp_kernel.png``) to ``out_dir``; with ``scenario``,
    also ``scenario_calibrated.toml``, the scenario ready for ``infer``, ``montecarlo`` and the
    others, with the modelling error ``scenario_kernel`` (:data:`SCENARIO_KERNELS`).

    Args:
        cal: the calibration.
        out_dir: output directory (created).
        figure: also write the figure (needs ``scenario``: it draws the fitted kernel,
            :func:`inference.workflows.calibration_figure.plot_calibration`).
        orbit_frequency_hz: adds the orbital-band power comparison to the JSON, Hz.
        scenario: the calibrated scenario to write.
        scenario_kernel: ``"empirical"`` (default: ``kernel = "empirical"``, calibrated now or read
            from the kernel cache, :func:`empirical_scenario`) or ``"fitted"`` (the fitted
            ``[inference]`` keys; the comments say on which orbit and arc they hold).
        progress: announce and show the progress of the empirical calibration.

    Returns:
        ``{"gp_kernel_json": path, ["scenario_toml": path,] ["gp_kernel_png": path]}`` and, with
        ``scenario``, ``"scenario_kernel"``: the record written to ``gp_kernel.json`` under that
        key (``{"kind": "empirical", "hash", "path", "cached", ...}`` or ``{"kind": "fitted",
        "fitted_on": ...}``).
    """
    import tomli_w

    if scenario_kernel not in SCENARIO_KERNELS:
        raise ValueError(f"scenario_kernel: expected one of {', '.join(SCENARIO_KERNELS)}, got {scenario_kernel!r}")
    if figure and scenario is None:
        raise ValueError("scenario: the figure draws the calibrated scenario's kernels; pass the scenario "
                         "(or figure=False)")
    out = output_dir(out_dir)
    doc = cal.to_json_dict(orbit_frequency_hz)
    files: dict = {}
    if scenario is not None:
        doc["fitted_on"] = cal.fitted_on(scenario)
        path = out / "scenario_calibrated.toml"
        if scenario_kernel == "empirical":
            toml, record = empirical_scenario(scenario, cal.series.degree, progress=progress)
            header = _empirical_header(scenario, record)
            kernel = {"kind": "empirical", **{k: record[k] for k in ("hash", "path", "cached", "calibration_s")},
                      "error_series": record["inference"]["error_series"], "calibration": record["calibration"]}
        else:
            toml, header = cal.calibrated_scenario(scenario), _fitted_header(cal, scenario)
            kernel = {"kind": "fitted", "fitted_on": doc["fitted_on"]}
        path.write_text(header + tomli_w.dumps(toml))
        doc["scenario_kernel"] = kernel
        files["scenario_toml"] = path
    files = {"gp_kernel_json": write_json(out / "gp_kernel.json", doc), **files}
    if figure:
        files["gp_kernel_png"] = plot_calibration(cal, scenario, out / "gp_kernel.png")
    if scenario is not None:
        files["scenario_kernel"] = doc["scenario_kernel"]
    return files
