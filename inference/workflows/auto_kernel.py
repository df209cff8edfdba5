"""``[inference] kernel = "auto"``: the modelling-error kernel calibrated on the scenario's own
orbit and epoch, cached on disk.

A scenario with ``kernel = "auto"`` sets no ``gp_*`` key.  :func:`resolve_kernel` runs
:func:`inference.workflows.calibrate.calibrate_gp` with ``error="full"`` and the defaults of
``thrust-oed calibrate SCENARIO --error full`` (the whole truth-minus-model error along the
orbit over the maneuver's arc, short derivative-of-EQ kernels plus bands at 0-3 cycles per
revolution; seed 000 Eq. 10 and Sections 5-6) and returns the scenario with the fitted
``[inference]`` keys, ``kernel = "explicit"``.  Every command that uses the kernel (``infer``,
``verify --model full``, ``montecarlo``, ``diagnose``, ``schedule --model full``, ``trade
--model full`` / ``--infer``) goes through this one function; the layers below refuse an
unresolved ``"auto"`` (:func:`inference.noise.kernels.scenario_kernels`).

**Cache.**  ``$THRUST_OED_KERNEL_CACHE`` if set, else ``~/.cache/thrust-oed/kernels``; one
file ``<hash>.toml`` per calibration (its ``[inference]`` table and a ``[calibration]``
record of the inputs).  The hash (:func:`kernel_hash`) covers everything the calibration
reads: the orbit and epoch, the spacecraft, the ``[truth]`` force model and space weather
(not its noise and seed), the model settings of ``[inference]`` (gravity degree and any
other model option; not the estimator's ensemble, priors, step or seed), the arc length,
the calibration's own settings and :func:`calibration_code_version` (the source of the
modules the calibration runs and of the model's force terms, and brahe's version).  Change any of them and the kernel is
recalibrated (~8 s for the 16 h seed 000 arc); otherwise it is read back in milliseconds.
"""

from __future__ import annotations

import dataclasses
import hashlib
import inspect
import json
import os
import sys
import time
import tomllib
from functools import lru_cache
from pathlib import Path

from inference.noise.empirical import CHAIN_ARC_H, CHAIN_SHIFT_H
from inference.workflows import calibrate as _calibrate
from inference.workflows.calibrate import calibrate_gp
from oed.results import to_jsonable
from oed.scenario import GP_KEYS, Scenario, document_with_kernel, scenario_from_dict

__all__ = ["CACHE_ENV", "AUTO_CALIBRATION", "kernel_cache_dir", "calibration_code_version", "kernel_inputs",
           "kernel_hash", "apply_kernel", "needs_calibration", "resolve_kernel", "describe_kernel", "kernel_task"]

CACHE_ENV = "THRUST_OED_KERNEL_CACHE"
AUTO_CALIBRATION = {"error": "full", "arcs": 4, "slow_drag_hours": 8.0}
"""The options of :func:`calibrate_gp` that ``kernel = "auto"`` sets (the rest are its defaults):
``thrust-oed calibrate SCENARIO --error full --arcs 4 --slow-drag-hours 8``, the band powers
averaged over four RAAN of the orbit and the drag's slow drift in an 8 h along-track band
(docs/validation/monte-carlo.md, "the error budget")."""

_CODE_MODULES = ("inference.workflows.calibrate", "inference.noise.empirical", "inference.noise.calibration",
                 "inference.noise.band_fit", "inference.noise.kernels", "inference.noise.band_shapes",
                 "inference.truth.model_error", "inference.truth.forces",
                 "inference.truth.thrust", "inference.dynamics.forces", "inference.dynamics.atmosphere",
                 "inference.dynamics.density_trend", "oed.frames",
                 "oed.constants")
"""The calibration's code: the fit, the model-error series, the truth's forces and the model's
force terms (what the model absorbs, e.g. its drag, decides what is left as modelling error)."""
_ESTIMATOR_ONLY = ("ensemble_size", "seed", "step_s", "position_sigma_m", "velocity_width_m_s", "drag_range_um_s2",
                   "thrust_range_um_s2", "process_noise", "position_prior", "velocity_prior", "drag_prior",
                   "thrust_prior", "chunk_size", "kernel")
"""``[inference]`` settings the calibration never reads (every other one enters the hash)."""
_TRUTH_NOT_READ = ("noise_sigma_m", "seed")


def kernel_cache_dir() -> Path:
    """The kernel cache folder (created): ``$THRUST_OED_KERNEL_CACHE`` or ``~/.cache/thrust-oed/kernels``."""
    env = os.environ.get(CACHE_ENV)
    path = Path(env).expanduser() if env else Path.home() / ".cache" / "thrust-oed" / "kernels"
    path.mkdir(parents=True, exist_ok=True)
    return path


@lru_cache(maxsize=1)
def calibration_code_version() -> str:
    """SHA-256 (16 hex digits) of the source of :data:`_CODE_MODULES` and of brahe's version:
    an edit of the model-error series, the fit, the truth's or the model's forces invalidates
    every cached kernel."""
    from importlib.metadata import version
    from importlib.util import find_spec

    h = hashlib.sha256(f"brahe {version('brahe')}".encode())
    for name in _CODE_MODULES:
        h.update(Path(find_spec(name).origin).read_bytes())
    return h.hexdigest()[:16]


SECONDS_PER_HOUR = 0.46
"""Wall time of the calibration per hour of brahe model error (JGM-3 70x70 against the model, 5 s
samples), s: 230 s for the four-day campaign's 504 h (24 h plus four arcs of 120 h) on 2 cores."""


def calibration_hours(settings: dict) -> float:
    """Hours of model error a calibration with these :func:`calibrate_gp` settings computes: the arc,
    plus with the error arcs ``arcs`` arcs of the arc and its windows' shifts."""
    h = float(settings["hours"])
    if not settings.get("error_arcs"):
        return h
    from inference.workflows.calibrate import ERROR_SHIFT_H

    shift = max(h, ERROR_SHIFT_H) if settings.get("shift_hours") is None else float(settings["shift_hours"])
    return h + int(settings["arcs"]) * (h + shift)


def _calibration_settings(scenario: Scenario, options: dict | None = None) -> dict:
    """:func:`calibrate_gp`'s keyword arguments under ``kernel = "auto"`` (its defaults with
    :data:`AUTO_CALIBRATION`, then ``options``; degree and arc from the scenario: the maneuver's
    duration, or for an arc over 1.25 chunks one chunk, :data:`inference.noise.empirical.CHAIN_ARC_H`,
    so that the calibration's cost does not grow with the arc)."""
    skip = {"scenario", "progress"}
    out = {k: p.default for k, p in inspect.signature(_calibrate.calibrate_gp).parameters.items() if k not in skip}
    out.update(AUTO_CALIBRATION)
    unknown = sorted(set(options or {}) - set(out))
    if unknown:
        raise ValueError(f"calibration: expected options of calibrate_gp ({', '.join(sorted(out))}), "
                         f"got {', '.join(unknown)}")
    out.update(options or {})
    out["degree"] = scenario.inference.gravity_degree if out["degree"] is None else out["degree"]
    T = scenario.maneuver.duration_h
    if out["hours"] is None and T > 1.25 * CHAIN_ARC_H:  # a long arc: one chunk of its chained covariance,
        out["hours"] = CHAIN_ARC_H                          # its windows shifted over up to four days
        if out["shift_hours"] is None:
            out["shift_hours"] = min(T, CHAIN_SHIFT_H)
    elif out["hours"] is None:
        out["hours"] = T
    return out


def kernel_inputs(scenario: Scenario, options: dict | None = None) -> dict:
    """Everything the auto calibration of ``scenario`` (with the calibration ``options`` over
    :data:`AUTO_CALIBRATION`) depends on (the input of :func:`kernel_hash`).

    Returns:
        dict of plain values: ``orbit`` (epoch, elements), ``spacecraft``, ``truth`` (force
        model and space weather), ``model`` (``[inference]`` model settings), ``calibration``
        (the options of :func:`calibrate_gp`, arc length included) and ``code``.
    """
    o = scenario.orbit
    inference = {k: v for k, v in dataclasses.asdict(scenario.inference).items()
                 if k not in _ESTIMATOR_ONLY and k not in GP_KEYS}
    truth = {k: v for k, v in dataclasses.asdict(scenario.truth).items() if k not in _TRUTH_NOT_READ}
    orbit = {"epoch": o.epoch.isoformat(), "elements": o.keplerian().tolist()}
    d = {"orbit": orbit, "spacecraft": dataclasses.asdict(scenario.spacecraft), "truth": truth, "model": inference,
         "calibration": _calibration_settings(scenario, options), "code": calibration_code_version()}
    return _drop_none(to_jsonable(d))


def _drop_none(d):
    if isinstance(d, dict):
        return {k: _drop_none(v) for k, v in d.items() if v is not None}
    return d


def kernel_hash(scenario: Scenario, options: dict | None = None) -> str:
    """SHA-256 (16 hex digits) of :func:`kernel_inputs`: the cache key."""
    return hashlib.sha256(json.dumps(kernel_inputs(scenario, options), sort_keys=True).encode()).hexdigest()[:16]


def apply_kernel(scenario: Scenario, settings: dict) -> Scenario:
    """``scenario`` with the ``[inference]`` keys ``settings`` (a calibration's
    :meth:`~inference.noise.calibration.CalibrationResult.inference_settings`) and
    ``kernel = "explicit"``, validated by the scenario parser.

    Args:
        scenario: the scenario (any ``kernel``).
        settings: ``gp_*`` keys (and ``gravity_degree``) in their TOML form.

    Returns:
        The scenario with the concrete kernel (its TOML document updated too; the other
        fields as they were).

    Raises:
        ValueError: the scenario has no TOML document (``Scenario.raw``).
    """
    if not scenario.raw:
        raise ValueError(f"scenario '{scenario.name}': a kernel is written into the scenario's TOML document; "
                         "load it with load_scenario")
    parsed = scenario_from_dict(document_with_kernel(scenario.raw, settings), source=scenario.source)
    kernel = {k: getattr(parsed.inference, k) for k in (*GP_KEYS, "gravity_degree", "kernel")}
    return scenario.replace(inference=dataclasses.replace(scenario.inference, **kernel), raw=parsed.raw)


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    tmp.replace(path)


def _read_cached(path: Path, key: str) -> dict | None:
    """The cached ``{"inference": ..., "calibration": ...}`` of ``key``, or ``None`` (missing,
    unreadable or another key's: then it is recomputed)."""
    try:
        doc = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError):
        return None
    if doc.get("calibration", {}).get("hash") != key or "inference" not in doc:
        return None
    return doc


def needs_calibration(scenario: Scenario, *, cache_dir: str | Path | None = None,
                      calibration: dict | None = None) -> bool:
    """Whether :func:`resolve_kernel` of ``scenario`` will calibrate (``kernel = "auto"`` or
    ``"empirical"`` not in the cache): a command then starts its compiles first, to run beside
    the calibration (:func:`inference.dynamics.precompile.start_compiles`)."""
    mode = scenario.inference.kernel
    if mode not in ("auto", "empirical"):
        return False
    if mode == "empirical":
        calibration = {**(calibration or {}), "error_arcs": True}
    key = kernel_hash(scenario, calibration)
    root = Path(cache_dir) if cache_dir is not None else kernel_cache_dir()
    if _read_cached(root / f"{key}.toml", key) is None:
        return True
    return mode == "empirical" and not (root / f"{key}.npz").is_file()


def resolve_kernel(scenario: Scenario, *, progress: bool = False, cache_dir: str | Path | None = None,
                   calibration: dict | None = None) -> tuple[Scenario, dict]:
    """The scenario with a concrete modelling-error kernel, and which kernel it is.

    ``kernel = "explicit"``: returned unchanged.  ``kernel = "auto"``: the kernel of
    :func:`calibrate_gp` (``error="full"``) on the scenario's orbit, epoch and arc, read from
    the cache when :func:`kernel_hash` matches, else calibrated and cached.

    Args:
        scenario: the scenario.
        progress: announce a calibration on stderr and show its progress bar.
        cache_dir: the cache folder (default :func:`kernel_cache_dir`).
        calibration: options of :func:`calibrate_gp` over :data:`AUTO_CALIBRATION` (a study's
            trial, e.g. ``{"mean_bins": "model"}``; they enter the hash, so such kernels are
            cached apart).

    Returns:
        ``(scenario, record)``; ``record`` is ``{"kernel": "explicit", "source": ...}`` or
        ``{"kernel": "auto", "hash", "cached" (bool), "path", "calibration_s" (the wall time of the
        calibration, s), "inference" (the keys set)}``, for ``posterior.json`` and the terminal.
    """
    mode = scenario.inference.kernel
    if mode not in ("auto", "empirical"):
        from inference.information.design import kernel_note

        return scenario, {"kernel": "explicit", "source": kernel_note(scenario)["source"]}
    if mode == "empirical":
        calibration = {**(calibration or {}), "error_arcs": True}
    key = kernel_hash(scenario, calibration)
    root = Path(cache_dir) if cache_dir is not None else kernel_cache_dir()
    root.mkdir(parents=True, exist_ok=True)
    path = root / f"{key}.toml"
    arcs_path = root / f"{key}.npz"
    doc = _read_cached(path, key)
    if doc is not None and mode == "empirical" and not arcs_path.is_file():
        doc = None  # the error series went missing: calibrate again
    cached = doc is not None
    if not cached:
        import tomli_w

        settings = _calibration_settings(scenario, calibration)
        if progress:
            h = calibration_hours(settings)
            print(f"kernel = '{mode}': calibrating the modelling-error kernel on the orbit of '{scenario.name}' "
                  f"({h:g} h of brahe model error at {settings['step_s']:g} s, about {h * SECONDS_PER_HOUR:.0f} s on "
                  f"2 cores; cached as {path})", file=sys.stderr)
        t0 = time.perf_counter()
        cal = calibrate_gp(scenario, progress=progress, **settings)
        inference = cal.inference_settings()
        if mode == "empirical":
            tmp = arcs_path.with_name(f"{key}.{os.getpid()}.tmp.npz")
            cal.error_arcs.save(tmp)
            tmp.replace(arcs_path)
            inference["error_series"] = str(arcs_path)
        doc = {"inference": inference,
               "calibration": {"hash": key, "scenario": scenario.name, "calibration_s": time.perf_counter() - t0,
                               "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                               "inputs": kernel_inputs(scenario, calibration)}}
        _write_atomic(path, tomli_w.dumps(doc))
    record = {"kernel": mode, "hash": key, "cached": cached, "path": str(path),
              "calibration_s": float(doc["calibration"]["calibration_s"]), "inference": doc["inference"]}
    return apply_kernel(scenario, doc["inference"]), record


def describe_kernel(record: dict) -> str:
    """One line for the terminal: which kernel a command uses (a :func:`resolve_kernel` record)."""
    if record["kernel"] not in ("auto", "empirical"):
        return f"kernel: explicit, {record['source']}"
    how = "read from the cache" if record["cached"] else f"calibrated now in {record['calibration_s']:.1f} s"
    inf = record["inference"]
    if record["kernel"] == "empirical":
        return (f"kernel: empirical, the model error of this orbit's calibration arcs ({how}; hash {record['hash']}; "
                f"{inf['error_series']})")
    return (f"kernel: auto, calibrated on this orbit ({how}; hash {record['hash']}): "
            f"{'/'.join(inf['gp_kernel'])} scale {'/'.join(f'{x:g}' for x in inf['gp_scale_um_s2'])} um/s^2, "
            f"{len(inf['gp_bands'])} bands")


def kernel_task(task: dict) -> dict:
    """A campaign task (module level, so process pools and Dask workers can run it): the
    :func:`resolve_kernel` record of the scenario document ``task["scenario_raw"]`` (calibrated,
    or read from the worker's cache).

    Args:
        task: ``{"id", "scenario_raw"}`` (a ``kernel = "auto"`` document) and optionally
            ``"calibration"`` (:func:`resolve_kernel`'s options).

    Returns:
        ``{"id", "wall_time_s", "cpu_time_s"}`` and the record (``hash``, ``cached``, ``calibration_s``,
        ``inference``: the kernel's ``[inference]`` keys).
    """
    t0, c0 = time.perf_counter(), time.process_time()
    _, record = resolve_kernel(scenario_from_dict(task["scenario_raw"], source=f"kernel task {task['id']}"),
                               calibration=task.get("calibration"))
    return {"id": task["id"], **record, "wall_time_s": time.perf_counter() - t0, "cpu_time_s": time.process_time() - c0}
