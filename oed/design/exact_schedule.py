"""``schedule`` on an information model other than the analytic one (``--model full``):
multistart IPOPT (:mod:`oed.design.exact`) from the uniform schedule, the CW designer's
optimum and random starts; the model's lower bound; the "uniform is near-optimal" verdict.

The model object (built by the caller, e.g. :func:`inference.information.design.full_model`)
provides ``names``, ``evaluate`` (:class:`oed.design.exact.InformationModel`),
``sigma(tau_s, segments_s, angles_deg)``, ``criterion_index(parameters)``,
``check(problem, mode)`` and ``check_separable(tau_s, segments_s, angles_deg, idx, what)``
(raise when the model cannot make or separate a design),
``bound(problem, segments_s, angles_deg, idx, criterion)`` -> ``{"value", "kind"}`` and
``kernel`` (a dict describing its modelling error).
"""

from __future__ import annotations

import numpy as np

from oed.design.exact import ExactDesign, optimize_exact
from oed.design.local import optimize_design
from oed.design.problem import DesignProblem
from oed.parameters import parameter_unit

__all__ = ["NEAR_OPTIMAL", "exact_schedule", "improvement"]

NEAR_OPTIMAL = 0.02
"""An optimum within 2 % of uniform (in the criterion) is reported as near-optimal."""


def improvement(value_uniform: float, value: float, criterion: str, k: int) -> float:
    """Relative reduction of the criterion against uniform (D: of the k-th root of det)."""
    if criterion == "D":
        return float(-np.expm1((value - value_uniform) / k))
    return float(1.0 - value / value_uniform)


def exact_schedule(problem: DesignProblem, model, mode: str, *, directions: bool, max_off_axis_deg: float,
                   angles0_deg, seed: int = 0, multistart: int = 2, progress: bool = False) -> dict:
    """Optimise on ``model`` and return the ``result.json`` content (module docstring)."""
    crit = problem.criterion
    crit_params = [problem.names[i] for i in problem.idx]
    idx = model.criterion_index(crit_params)
    ang0 = np.asarray(angles0_deg, dtype=float).reshape(-1, 2)
    model.check(problem, mode)
    if not directions:  # a designed direction may separate what the planned one cannot: checked after
        model.check_separable(problem.tau_nominal_s, problem.segments_s, ang0, idx, "the scenario's schedule")
    layout = ExactDesign(problem, model, idx, mode, directions=directions, max_off_axis_deg=max_off_axis_deg)
    extra = []
    if not np.any(ang0):  # the analytic designer's optimum (along-track thrust only) as a start
        cw = optimize_design(problem, mode=mode, seed=seed, multistart=0)
        extra.append(("cw-optimised", cw.tau_s, cw.segments_s))
    best, starts = optimize_exact(layout, crit, np.radians(ang0), seed=seed, multistart=multistart,
                                  extra_starts=extra, progress=progress)
    if directions:
        model.check_separable(best.tau_s, best.segments_s, np.degrees(best.angles_rad), idx, "the designed plan")
    tau_u, seg_u = problem.tau_nominal_s, problem.segments_s
    value_u = float(model.evaluate(tau_u, seg_u, ang0, idx=idx, criterion=crit).value)
    ang_best = np.degrees(best.angles_rad)
    sig_u = model.sigma(tau_u, seg_u, ang0)
    sig_o = model.sigma(best.tau_s, best.segments_s, ang_best)
    bound = model.bound(problem, best.segments_s, ang_best, idx, crit)
    gain = improvement(value_u, best.value, crit, len(idx))
    gain_max = improvement(value_u, bound["value"], crit, len(idx))
    ok_values = [s.value for s in starts if s.success and np.isfinite(s.value)]
    spread = (max(ok_values) / min(ok_values) - 1.0) if crit != "D" and len(ok_values) > 1 else (
        float(np.expm1((max(ok_values) - min(ok_values)) / len(idx))) if len(ok_values) > 1 else 0.0)
    near = gain < NEAR_OPTIMAL
    if near:
        msg = (f"uniform is near-optimal here: the best of {len(starts)} starts improves {crit}"
               f"({', '.join(crit_params)}) by {100 * gain:.2f} % (< {100 * NEAR_OPTIMAL:g} %); "
               f"the grid bound allows at most {100 * gain_max:.2f} %")
    else:
        msg = (f"the optimised design improves {crit}({', '.join(crit_params)}) by {100 * gain:.2f} % over uniform; "
               f"the grid bound allows at most {100 * gain_max:.2f} %")
    violations = problem.time_violations(best.tau_s) + (
        problem.segment_violations(best.segments_s) if mode != "measurements" else [])
    success = best.success and not violations
    return {
        "model": "full",
        "kernel": model.kernel,
        "measurement_times_s": best.tau_s,
        "segments_h": best.segments_s / 3600.0,
        "segments_h_initial": seg_u / 3600.0,
        "thrust_pitch_deg": ang_best[:, 0], "thrust_yaw_deg": ang_best[:, 1],
        "thrust_pitch_deg_initial": ang0[:, 0], "thrust_yaw_deg_initial": ang0[:, 1],
        "optimize_direction": bool(directions),
        "uniform_times_s": tau_u,
        "parameters": list(model.names),
        "units": {p: parameter_unit(p) for p in model.names},
        "sigma_uniform": sig_u,
        "sigma_optimized": sig_o,
        "change_percent": {k: 100.0 * (sig_o[k] / sig_u[k] - 1.0) for k in model.names},
        "criterion": {"name": crit, "parameters": crit_params, "value_uniform": value_u, "value_optimized": best.value},
        "lower_bound": bound["value"],
        "lower_bound_kind": bound["kind"],
        "gap": float(np.expm1((best.value - bound["value"]) / len(idx))) if crit == "D" else
        float((best.value - bound["value"]) / abs(bound["value"])),
        "improvement_percent": 100.0 * gain,
        "max_improvement_percent": 100.0 * gain_max,
        "near_optimal": near,
        "message": msg,
        "multistart_spread_percent": 100.0 * spread,
        "solver_status": best.status if not violations else "infeasible: " + "; ".join(violations),
        "success": success,
        "constraints": {
            "min_spacing_min": problem.min_spacing_s / 60.0,
            "achieved_min_spacing_min": float(np.min(np.diff(best.tau_s)) / 60.0),
            "blackout_h": problem.blackout_s / 3600.0,
            "max_off_axis_deg": float(max_off_axis_deg),
            "violations": violations,
        },
        "starts": [
            {"start": s.start, "value": s.value, "status": s.status, "iterations": s.iterations,
             "wall_time_s": s.wall_time_s}
            for s in starts
        ],
    }
