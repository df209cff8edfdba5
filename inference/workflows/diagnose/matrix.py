"""The test matrix of ``thrust-oed diagnose`` (issue 12): brahe arcs of seed 000's orbit drawn
space-filling over arc length, measurement spacing and firing fraction, with the two
kernels (seed 000's Table 3 and the ``kernel = "empirical"`` calibration of seed 000's 16 h
arc against this model, :data:`CALIBRATED_KERNEL`), each with one effect hidden at a multiple of its
minimum detectable strength, or nothing hidden (natural Sun and Moon).

One arc (:func:`run_arc`, the campaign task of ``studies/diagnose_matrix.py``):

1. the scenario: seed 000's orbit at the drawn RAAN, seed 000's epoch, thrust 25 um/s^2 from t = 0 over the
   drawn fraction of the arc, measurements every ``interval_min`` (no minimum spacing), the
   model's drag density :data:`DRAG_DENSITY` (the default of new scenarios; the built-ins
   keep seed 000's constant drag);
2. the effect's minimum detectable strength along the drawn direction, from the plan of
   these measurement times (:func:`inference.workflows.diagnose.plan.plan_problem`; for
   ``drag_variation``, whose signature is a relative density change, at the drag of the
   effect-free truth instead of the prior centre: seed 000's U[0, 7] centre, 3.5 um/s^2,
   against the truth's 2.25 made its MDS 0.64x the data's), and the
   strength hidden = multiple x that; an arc whose strength leaves the registry's plausible
   bounds is skipped (reported, not diagnosed): there the effect is not physical;
3. brahe truth (JGM-3 70x70, NRLMSISE-00, SRP 0.025 m^2/kg with eclipses) with the effect
   switched on through :class:`inference.truth.forces.ForceToggles` (:data:`KNOBS`); Sun
   and Moon off in effect arcs (the model lacks them: they would be a second hidden effect)
   and at natural strength in null arcs;
4. the diagnosis, and what it named, added and left.

``drag_variation`` is hidden as the NRLMSISE-00 density times the model's own shape
(:mod:`inference.truth.density_variation`; a direction uniform on the sphere of its trend and
day/night wave: the trend's minimum detectable strength, a density change of ~140 % over a
16 h arc, is beyond the plausible bounds, so the plausible draws are mostly the wave).
Effects without a truth knob are not in the matrix: ``gravity_harmonics`` (not
screened while the GP modelling error is on) and ``empirical_1cpr`` (the catch-all).
"""

from __future__ import annotations

import hashlib
import time
import tomllib
from functools import lru_cache

import numpy as np
from scipy.stats import qmc

from inference.dynamics.effects import get_effect
from oed.scenario import GP_KEYS, builtin_toml, scenario_from_dict

__all__ = [
    "BASE",
    "CALIBRATED_KERNEL",
    "DOMAIN",
    "DRAG_DENSITY",
    "KERNELS",
    "KNOBS",
    "MATRIX_EFFECTS",
    "arc_scenario",
    "base_document",
    "calibrated_kernel_settings",
    "BIASING_SIGMA",
    "draw_cell",
    "run_arc",
    "named_or_inseparable",
    "screened_first",
    "summarize",
    "truth_include",
]

BASE = "seed000-example"
"""The built-in every arc starts from (orbit, epoch, spacecraft, truth)."""
CALIBRATED_KERNEL = "seed000-empirical"
"""The matrix's calibrated arm: ``kernel = "empirical"`` (the default of new scenarios) on
:data:`BASE`'s 16 h arc with the model's drag density :data:`DRAG_DENSITY`
(:func:`calibrated_kernel_settings`; one calibration, cached, serves every arc).  The built-in
``seed000-calibrated`` was fitted against constant drag: it carries the day-night density line
that the ``"nrlmsise"`` model now follows, which overstated the error in SRP's Sun-locked
direction and so the minimum detectable strength."""
KERNELS = (BASE, CALIBRATED_KERNEL)
DOMAIN = {"duration_h": (6.0, 16.0), "interval_min": (5.0, 20.0), "firing_fraction": (0.25, 0.5),
          "raan_deg": (0.0, 360.0)}
"""The drawn dimensions.  The orbit's shape, inclination and epoch stay seed 000's; its RAAN is
drawn, so that each arc meets another realisation of the truncated gravity field and another
Sun angle, as the minimum detectable strength assumes (it treats the modelling error as
zero-mean noise of covariance R; at one fixed RAAN every arc would see the same error
realisation, whose projection on an effect's signature is a fixed offset, not noise).  The
calibrated arm's covariance comes from calibration arcs at four RAAN, as in the campaign."""
THRUST_UM_S2 = 25.0
DRAG_DENSITY = "nrlmsise"
"""The model's ``inference.drag_density`` on every arc: what a user's new scenario has.  With
the built-ins' constant drag, NRLMSISE-00's day-night density variation (Sun-locked, like SRP)
took 15-40 % of the SRP signal's amplitude away on every arc (README, "The test matrix")."""
QUIET = {"sun": False, "moon": False}


def _srp(s, sc):
    nominal = sc.spacecraft.cr * sc.spacecraft.srp_area_m2 / sc.spacecraft.mass_kg
    return {**QUIET, "extra_srp_area_to_mass_m2_kg": float(s[0]) - nominal}


KNOBS = {
    "srp": _srp,
    "third_body_sun": lambda s, sc: {"sun": True, "moon": False, "sun_gm_scale": float(s[0])},
    "third_body_moon": lambda s, sc: {"sun": False, "moon": True, "moon_gm_scale": float(s[0])},
    "thrust_misalignment_radial": lambda s, sc: {**QUIET, "thrust_pitch_deg": float(s[0])},
    "thrust_misalignment_crosstrack": lambda s, sc: {**QUIET, "thrust_yaw_deg": float(s[0])},
    "thrust_timing_offset": lambda s, sc: {**QUIET, "thrust_start_offset_s": float(s[0]),
                                           "thrust_end_offset_s": float(s[1])},
    "thrust_drift": lambda s, sc: {**QUIET, "thrust_drift_frac": float(s[0])},
    "mass_depletion": lambda s, sc: {**QUIET, "thrust_mass_depletion_per_h": float(s[0])},
    "measurement_bias": lambda s, sc: {**QUIET, "measurement_bias_m": tuple(float(x) for x in s)},
    "drag_variation": lambda s, sc: {**QUIET, "drag_density_variation": tuple(float(x) for x in s),
                                     "drag_variation_duration_s": float(sc.maneuver.duration_s)},
}
"""Effect -> ``(strength in the effect's units, scenario) -> ForceToggles fields``."""
MATRIX_EFFECTS = tuple(KNOBS)


def _direction(effect: str, rng) -> list[float]:
    """A unit direction of the effect's parameters: random sign for a signed scalar,
    positive for a strength that cannot be negative, the end shift for the timing (a firing
    from the epoch has no observable start), uniform on the sphere for the bias and the
    density variation."""
    if effect in ("measurement_bias", "drag_variation"):
        v = rng.standard_normal(3)
        return (v / np.linalg.norm(v)).tolist()
    if effect == "thrust_timing_offset":
        return [0.0, float(rng.choice([-1.0, 1.0]))]
    if get_effect(effect).bounds[0][0] >= 0.0:
        return [1.0]
    return [float(rng.choice([-1.0, 1.0]))]


def draw_cell(effect: str | None, multiple: float, start: int, count: int, biasing: bool = False) -> list[dict]:
    """Samples ``start .. start + count - 1`` of one cell of the matrix (deterministic).

    The geometry is a scrambled Sobol sequence over :data:`DOMAIN` seeded by the cell
    (so a cell can be topped up with its next points); kernels alternate.

    Args:
        effect: a :data:`MATRIX_EFFECTS` name, or ``None`` for the null arcs.
        multiple: strength in units of the minimum detectable strength (ignored for null arcs).
        start, count: which samples of the cell.
        biasing: the cell's biasing top-up (its own sequence, ids ``"<cell>+biasing#i"``): arcs
            whose hidden effect would bias the thrust by more than :data:`BIASING_SIGMA` if
            missed, the others skipped before their truth is simulated; they add to the cell's
            thrust check only (its detection rates stay those of the space-filling draws).
    """
    if effect is not None and effect not in KNOBS:
        raise ValueError(f"effect: expected one of {', '.join(MATRIX_EFFECTS)} or None, got {effect!r}")
    if start < 0 or count < 0:
        raise ValueError(f"start, count: expected non-negative sample indices, got {start}, {count}")
    if count == 0:
        return []
    if biasing and effect is None:
        raise ValueError("biasing: null arcs hide no effect, so none biases the thrust")
    cell = "null" if effect is None else f"{effect}@{multiple:g}"
    seed = int(hashlib.sha256((cell + "+biasing" * biasing).encode()).hexdigest()[:8], 16)
    sob = qmc.Sobol(len(DOMAIN), scramble=True, seed=seed)
    n = start + count
    u = sob.random(1 << int(np.ceil(np.log2(max(n, 2)))))[start:n]
    lo = np.array([v[0] for v in DOMAIN.values()])
    hi = np.array([v[1] for v in DOMAIN.values()])
    pts = qmc.scale(u, lo, hi)
    out = []
    for i, p in zip(range(start, n), pts):
        rng = np.random.default_rng([seed, i])
        d = dict(zip(DOMAIN, (float(x) for x in p)))
        d.update(id=f"{cell}#{i:03d}", cell=cell, effect=effect, multiple=None if effect is None else multiple,
                 kernel=KERNELS[i % 2], seed=int(seed % 100000) * 1000 + i,
                 direction=None if effect is None else _direction(effect, rng))
        if biasing:
            d.update(id=f"{cell}+biasing#{i:03d}", min_bias_sigma=BIASING_SIGMA)
        out.append(d)
    return out


def base_document(kernel: str) -> dict:
    """The scenario document every arc of ``kernel`` (one of :data:`KERNELS`) starts from:
    :data:`BASE` with drag density :data:`DRAG_DENSITY`, and for :data:`CALIBRATED_KERNEL`
    its kernel keys (:func:`calibrated_kernel_settings`)."""
    doc = tomllib.loads(builtin_toml(BASE))
    doc.setdefault("inference", {})["drag_density"] = DRAG_DENSITY
    if kernel == CALIBRATED_KERNEL:
        inf = {k: v for k, v in doc["inference"].items() if k not in GP_KEYS}
        doc["inference"] = {**inf, **calibrated_kernel_settings()}
    elif kernel != BASE:
        raise ValueError(f"kernel: expected one of {', '.join(KERNELS)}, got {kernel!r}")
    return doc


@lru_cache(maxsize=1)
def calibrated_kernel_settings() -> dict:
    """The ``[inference]`` kernel keys of :data:`CALIBRATED_KERNEL`: ``kernel = "empirical"``
    resolved (:func:`inference.workflows.auto_kernel.resolve_kernel`, from the kernel cache when
    it holds it) on :data:`BASE` with drag density :data:`DRAG_DENSITY` and no ``gp_*`` key."""
    from inference.workflows.auto_kernel import resolve_kernel

    doc = tomllib.loads(builtin_toml(BASE))
    inf = {k: v for k, v in doc.get("inference", {}).items() if k not in GP_KEYS}
    doc["inference"] = {**inf, "drag_density": DRAG_DENSITY, "kernel": "empirical"}
    doc["name"] = CALIBRATED_KERNEL
    _, record = resolve_kernel(scenario_from_dict(doc, source=f"diagnose matrix kernel {CALIBRATED_KERNEL}"))
    return dict(record["inference"])


def arc_scenario(sample: dict):
    """The arc's scenario (module docstring, step 1)."""
    doc = base_document(sample["kernel"])
    T = sample["duration_h"]
    doc["name"] = f"matrix-{sample['id']}"
    if "raan_deg" in sample:  # arcs recorded before the RAAN was drawn have seed 000's
        doc["orbit"]["raan_deg"] = sample["raan_deg"]
    doc["maneuver"].update(duration_h=T, segments_h=[[0.0, sample["firing_fraction"] * T]],
                           true_acceleration_um_s2=[THRUST_UM_S2])
    doc["measurements"]["interval_min"] = sample["interval_min"]
    doc["measurements"].pop("min_spacing_min", None)
    return scenario_from_dict(doc, source=f"diagnose matrix {sample['id']}")


def truth_include(effect: str | None, strength, scenario) -> dict:
    """The ForceToggles fields that hide ``effect`` at ``strength`` (its units; null: {})."""
    return {} if effect is None else KNOBS[effect](np.asarray(strength, float), scenario)


def _plausible(effect: str, strength) -> bool:
    return all(lo <= s <= hi for s, (lo, hi) in zip(strength, get_effect(effect).bounds))


def run_arc(sample: dict) -> dict:
    """One arc of the matrix (module docstring); JSON-serialisable."""
    from inference.truth.simulate import simulate_truth
    from inference.workflows.diagnose.workflow import (
        DiagnosisSettings,
        default_candidates,
        diagnose,
    )
    from inference.workflows.diagnose.plan import plan_problem
    from inference.workflows.diagnose.power import EffectGeometry, nearest_alias

    t0 = time.perf_counter()
    sc = arc_scenario(sample)
    st = DiagnosisSettings()
    cands = default_candidates(sc)
    effect = sample["effect"]
    out = {k: sample[k] for k in ("id", "cell", "effect", "multiple", "kernel", *DOMAIN, "seed", "min_bias_sigma")
           if k in sample}
    out["measurements"] = int(sc.measurement_count)
    strength = None
    drag = None
    if effect == "drag_variation":  # its signature scales with the drag: plan at the truth's (effect-free) level
        drag = simulate_truth(sc, seed=sample["seed"], include=QUIET).mean_along_track_drag_um_s2
        out["plan_drag_um_s2"] = drag
    pb, fit = plan_problem(sc, sc.uniform_times_s(), cands, drag_um_s2=drag)
    if effect is None:
        out["natural_power"] = natural_power(pb, fit, len(cands), st.alpha)
    else:
        u = np.asarray(sample["direction"], float)
        geoms = {n: EffectGeometry(pb, fit, n) for n in cands}  # every candidate: the alias is the nearest
        g = geoms[effect]
        mds = g.mds_along(u, len(cands), st.alpha, st.power)
        strength = sample["multiple"] * mds * u
        alias, _ = nearest_alias(g, geoms)
        sep = g.beyond(geoms[alias]).mds_along(u, len(cands), st.alpha, st.power) if alias else float("inf")
        out.update(mds_along=mds, strength=strength.tolist(), direction=u.tolist(), alias=alias,
                   separable_along=sep if np.isfinite(sep) else None)
        if not (np.isfinite(mds) and _plausible(effect, strength)):
            out.update(skipped="strength outside the plausible bounds", runtime_s=time.perf_counter() - t0)
            return out
        out["predicted_thrust_bias"] = g.thrust_bias(strength)
        if _predicted_bias(out) <= sample.get("min_bias_sigma", -1.0):
            out.update(skipped="predicted thrust bias if missed within the top-up's threshold",
                       runtime_s=time.perf_counter() - t0)
            return out
    include = truth_include(effect, strength, sc)
    tr = simulate_truth(sc, seed=sample["seed"], include=include)
    res, _ = diagnose(sc, tr.times_s, tr.measured_positions_m, settings=st, true_thrust_um_s2=[THRUST_UM_S2])
    ambiguous = sorted({n for g in res["ambiguous"] for n in g})
    out.update(
        include={k: (list(v) if isinstance(v, tuple) else v) for k, v in include.items()},
        named_effects=res["named_effects"], unexplained=res["unexplained"], final_model=res["final_model"],
        ambiguous=ambiguous, gap=res["gap"], gap_closed=res["gap_closed"], status=res["status"], left=res["left"],
        named=effect is not None and effect in res["named_effects"],
        natural_screened=None if effect is not None else {n: screened_first(res, n) for n in REAL_IN_NULL},
        screened=effect is not None and screened_first(res, effect),
        named_or_ambiguous=effect is not None and (effect in res["named_effects"] or effect in ambiguous),
        named_or_inseparable=effect is not None and named_or_inseparable(out, res["named_effects"], ambiguous),
        thrust_before=res["thrust_before"]["a1"], thrust_after=res["thrust_after"]["a1"],
        ambiguity_thrust=[a["thrust"] for a in res["ambiguity_details"]],
        diagnosis_runtime_s=res["runtime_s"], runtime_s=time.perf_counter() - t0)
    if effect is not None:
        row = next(d for d in res["detectability"] if d["name"] == effect)
        out["data_mds"] = {p["name"]: p["mds"] for p in row["parameters"]}
        out["estimate"] = {q: v for q, v in res["final_parameters"].items() if q.startswith(effect + ".")}
        out["trace"] = [{"step": s["step"], "verdict": c.get("verdict"), "statistic": c.get("statistic")}
                        for s in res.get("candidates") or [] for c in s["candidates"] if c["name"] == effect]
    return out


def natural_power(problem, fit, k: int, alpha: float) -> dict:
    """The probability that the first screening finds the Sun and the Moon on an arc where
    both act at their natural strength (gm_scale 1): each body's score statistic is non-central
    chi^2 with noncentrality ``|U_e^T (P X_sun + P X_moon)|^2`` (``U_e`` the orthonormal basis of
    its own orthogonalised columns, :mod:`inference.workflows.diagnose.power`), so the other
    body's signal counts where their signatures overlap.  What the null arcs' Sun and Moon
    detections are checked against (at 1.5x their minimum detectable strength they would leave
    the plausible bounds on nearly every arc of the matrix)."""
    from scipy import stats

    from inference.workflows.diagnose.power import EffectGeometry, detection_threshold

    geoms = {n: EffectGeometry(problem, fit, n) for n in REAL_IN_NULL}
    signal = sum(g.PX @ (np.ones(1) / g.scales) for g in geoms.values())
    out = {}
    for name, g in geoms.items():
        lam = float(np.sum((g.U.T @ signal) ** 2))
        out[name] = float(stats.ncx2.sf(detection_threshold(alpha, k, g.df), g.df, lam)) if g.df else 0.0
    return out


def named_or_inseparable(arc: dict, named: list, ambiguous: list) -> bool:
    """Whether an arc's hidden effect was named, or reported ambiguous with the alias that
    the plan of its measurement times said it cannot be told apart from at the hidden
    strength (``multiple x mds_along`` below ``separable_along``,
    :func:`inference.workflows.diagnose.power.separable_along`): then naming the pair is all
    the data allow, and the plan's table says so before the data exist."""
    effect = arc["effect"]
    if effect in named:
        return True
    alias, sep = arc.get("alias"), arc.get("separable_along")
    inseparable = sep is None or arc["multiple"] * arc["mds_along"] < sep
    return bool(alias) and inseparable and effect in ambiguous and alias in ambiguous


BIASING_SIGMA = 2.0
"""An arc's hidden effect is "biasing" when missing it would move the thrust by more than this
many sigma (its predicted bias at the hidden strength): the arcs of the thrust check."""


def _predicted_bias(r: dict) -> float:
    """The largest |thrust bias| / sigma the arc's hidden effect causes if missed (plan)."""
    return max((abs(b["bias_over_sigma"]) for b in r.get("predicted_thrust_bias") or []), default=0.0)


def screened_first(result: dict, effect: str) -> bool:
    """Whether the first screening of a diagnosis (``result``: ``diagnosis.json``) found ``effect``
    significant: the event the minimum detectable strength predicts (score statistic above the
    Holm threshold, :mod:`inference.workflows.diagnose.power`), before the confirmation that
    naming also needs."""
    steps = result.get("candidates") or []
    return bool(steps) and any(c["name"] == effect and c["significant"] for c in steps[0]["candidates"])


def _rate(k: int, n: int) -> dict:
    """k of n with the Wilson 95 % interval."""
    if n == 0:
        return {"k": 0, "n": 0, "rate": None, "interval_95": None}
    z, p = 1.96, k / n
    c = (p + z * z / (2 * n)) / (1 + z * z / n)
    h = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return {"k": k, "n": n, "rate": p, "interval_95": [float(c - h), float(c + h)]}


REAL_IN_NULL = ("third_body_sun", "third_body_moon")


def summarize(results: list[dict]) -> dict:
    """Rates per cell against the issue's goals: named at 3x >= 90 %, at 1.5x >= 70 %, at 1x
    80 +/- 15 % (``screened``: found significant by the first screening, the event the minimum
    detectable strength predicts, and ``named``: also confirmed; ``named_or_inseparable``: or
    reported ambiguous with the alias the plan says it cannot be told apart from, :func:`named_or_inseparable`);
    null arcs naming anything but the Sun or Moon <= 5 %; a named (or ambiguous) effect that
    biases the thrust by > 2 sigma (its predicted bias if missed at the hidden strength,
    ``predicted_thrust_bias``; the base fit's own error adds noise of 1 sigma) leaves < 1 sigma
    (``bias_after_rms_sigma``, and the fractions within 1 and 2 sigma of the reported thrust,
    which is the envelope of the ambiguous explanations when they disagree)."""
    done = [r for r in results if "skipped" not in r and "status" in r]
    cells = {}
    for r in results:
        c = cells.setdefault(r["cell"], {"effect": r["effect"], "multiple": r["multiple"], "skipped": 0, "runs": [],
                                         "topup": [], "topup_skipped": 0})
        topup = "min_bias_sigma" in r  # draw_cell(biasing=True): the thrust check only
        if "skipped" in r:
            c["topup_skipped" if topup else "skipped"] += 1
        elif "status" in r:
            c["topup" if topup else "runs"].append(r)
    out = {"arcs_diagnosed": len(done), "arcs_skipped": sum(c["skipped"] for c in cells.values()), "cells": {}}
    for name, c in sorted(cells.items()):
        runs = c["runs"]
        s = {"effect": c["effect"], "multiple": c["multiple"], "skipped": c["skipped"],
             "by_kernel": {k: sum(r["kernel"] == k for r in runs) for k in KERNELS}}
        if c["effect"] is None:
            alarms = [r for r in runs if any(n not in REAL_IN_NULL for n in r["named_effects"] + r["unexplained"])]
            s["false_alarm"] = _rate(len(alarms), len(runs))
            s["false_alarm_ids"] = [(r["id"], r["named_effects"] + r["unexplained"]) for r in alarms]
            s["real_detections"] = {n: sum(n in r["named_effects"] for r in runs) for n in REAL_IN_NULL}
            if runs and all(r.get("natural_power") for r in runs):  # arcs recorded before the field have none
                s["natural_check"] = {n: {"predicted_power": float(np.mean([r["natural_power"][n] for r in runs])),
                                          "screened": _rate(sum(r["natural_screened"][n] for r in runs), len(runs))}
                                      for n in REAL_IN_NULL}
        else:
            s["named"] = _rate(sum(r["named"] for r in runs), len(runs))
            if all("screened" in r for r in runs):  # arcs recorded before the field have none
                s["screened"] = _rate(sum(r["screened"] for r in runs), len(runs))
            s["named_or_ambiguous"] = _rate(sum(r["named_or_ambiguous"] for r in runs), len(runs))
            if all("named_or_inseparable" in r for r in runs):  # arcs recorded before the field have none
                s["named_or_inseparable"] = _rate(sum(r["named_or_inseparable"] for r in runs), len(runs))
            s["missed_ids"] = [r["id"] for r in runs if not r["named"]]
            big = [r for r in runs + c["topup"] if r["named_or_ambiguous"] and _predicted_bias(r) > BIASING_SIGMA]
            s["biasing_topup"] = {"diagnosed": len(c["topup"]), "skipped": c["topup_skipped"]}
            z = np.array([r["thrust_after"]["bias_over_sigma"] for r in big])
            s["bias_removed"] = _rate(int(np.sum(np.abs(z) < 1)), len(big))  # ~68 % for a calibrated sigma
            s["bias_after_within_2_sigma"] = _rate(int(np.sum(np.abs(z) < 2)), len(big))  # ~95 %
            s["bias_after_rms_sigma"] = float(np.sqrt(np.mean(z**2))) if z.size else None
        s["gap_not_closed"] = _rate(sum(not r["gap_closed"] for r in runs), len(runs))
        s["mean_runtime_s"] = float(np.mean([r["runtime_s"] for r in runs])) if runs else None
        out["cells"][name] = s
    return out
