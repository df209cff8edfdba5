"""``thrust-oed schedule``: optimise the measurement times and/or the thrust-segment
timing of a scenario and write ``result.json`` and figures."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from oed.design.local import optimize_design
from oed.design.problem import design_problem
from oed.design.relaxation import information_gain
from oed.parameters import parameter_unit
from oed.results import output_dir, write_json
from oed.scenario import Scenario, ScenarioError, load_scenario

__all__ = ["schedule"]


def schedule(scenario: Scenario | str, out: str | Path | None = None, criterion: str | None = None,
             parameters=None, optimize: str | None = None, seed: int = 0, multistart: int | None = None,
             figures: bool = True, model=None, optimize_direction: bool | None = None,
             progress: bool = False) -> dict:
    """Optimise a scenario's design and (if ``out`` is given) write ``result.json`` and figures.

    Args:
        model: ``None`` for the analytic CW model of seed 001, or an information model
            object (:mod:`oed.design.exact_schedule`; the CLI's ``--model full`` passes
            :func:`inference.information.design.full_model`).  A scenario with
            ``design.model = "full"`` needs one.
        optimize_direction: also choose each segment's thrust pitch and yaw (full model;
            default ``design.optimize_direction``).
        progress: a progress bar over the full model's IPOPT starts.

    Returns the result dictionary (the content of ``result.json``).
    """
    t0 = time.perf_counter()
    sc = load_scenario(scenario)
    mode = optimize or sc.design.optimize
    directions = sc.design.optimize_direction if optimize_direction is None else bool(optimize_direction)
    if model is None and (sc.design.model == "full" or directions):
        raise ScenarioError(
            "design.model: the full-dynamics model is built by the inference package; run `thrust-oed schedule "
            "--model full` or pass model=inference.information.design.full_model(scenario)"
        )
    if model is not None:
        return _write_exact(sc, out, figures, t0, mode, model, directions, criterion, parameters, seed, multistart,
                            progress)
    problem = design_problem(sc, criterion=criterion, parameters=parameters)
    res = optimize_design(problem, mode=mode, seed=seed, multistart=multistart)
    tau_u = problem.tau_nominal_s
    sig_u = problem.sigma(tau_u, problem.segments_s)
    sig_o = problem.sigma(res.tau_s, res.segments_s)
    crit_params = [problem.names[i] for i in problem.idx]
    result = {
        "scenario": sc.name,
        "model": "cw",
        "optimize": mode,
        "measurement_times_s": res.tau_s,
        "segments_h": res.segments_s / 3600.0,
        "segments_h_initial": problem.segments_s / 3600.0,
        "uniform_times_s": tau_u,
        "parameters": problem.names,
        "units": {p: parameter_unit(p) for p in problem.names},
        "sigma_uniform": sig_u,
        "sigma_optimized": sig_o,
        "change_percent": {k: 100.0 * (sig_o[k] / sig_u[k] - 1.0) for k in problem.names},
        "criterion": {
            "name": problem.criterion,
            "parameters": crit_params,
            "value_uniform": res.value_uniform,
            "value_optimized": res.value,
        },
        "lower_bound": res.lower_bound,
        "lower_bound_kind": res.lower_bound_kind,
        "gap": res.gap,
        "solver_status": res.status,
        "success": res.success,
        "constraints": {
            "min_spacing_min": problem.min_spacing_s / 60.0,
            "achieved_min_spacing_min": float(np.min(np.diff(res.tau_s)) / 60.0),
            "blackout_h": problem.blackout_s / 3600.0,
            "violations": problem.time_violations(res.tau_s)
            + (problem.segment_violations(res.segments_s) if mode != "measurements" else []),
        },
        "starts": [
            {"start": s.start, "value": s.value, "status": s.status, "iterations": s.iterations,
             "wall_time_s": s.wall_time_s}
            for s in res.starts
        ],
        "relaxation_wall_time_s": res.relaxation.wall_time_s if res.relaxation is not None else None,
    }
    if out is not None:
        outdir = output_dir(out)
        if figures:
            from oed.design.plots import plot_information_gain, plot_pseudoinverse

            plot_pseudoinverse(outdir / "pseudoinverse.png", problem,
                               {"constant": (tau_u, problem.segments_s), "optimised": (res.tau_s, res.segments_s)},
                               title=sc.name)
            t = np.linspace(0.0, problem.T_s, 2001)
            gain = information_gain(problem, t, res.tau_s, res.segments_s)
            plot_information_gain(outdir / "information_gain.png", t, gain, res.tau_s, res.segments_s,
                                  problem.criterion, [problem.names[i] for i in problem.idx], title=sc.name)
            result["figures"] = ["pseudoinverse.png", "information_gain.png"]
        result["wall_time_s"] = time.perf_counter() - t0
        write_json(outdir / "result.json", result)
    else:
        result["wall_time_s"] = time.perf_counter() - t0
    return result


def _write_exact(sc, out, figures, t0, mode, model, directions, criterion, parameters, seed, multistart,
                 progress) -> dict:
    from oed.design.exact_schedule import exact_schedule

    problem = design_problem(sc, criterion=criterion, parameters=parameters, along_track_only=False)
    man = sc.maneuver
    result = {"scenario": sc.name, "optimize": mode}
    result.update(exact_schedule(problem, model, mode, directions=directions,
                                 max_off_axis_deg=sc.design.max_off_axis_deg,
                                 angles0_deg=man.thrust_angles_deg,
                                 seed=seed, multistart=sc.design.multistart if multistart is None else multistart,
                                 progress=progress))
    if out is not None:
        outdir = output_dir(out)
        if figures:
            from oed.design.plots import plot_schedule

            plot_schedule(outdir / "schedule.png", result, title=f"{sc.name} (full model)")
            result["figures"] = ["schedule.png"]
    result["wall_time_s"] = time.perf_counter() - t0
    if out is not None:
        write_json(outdir / "result.json", result)
    return result


def format_table(result: dict) -> str:
    """The seed-001-style table: per parameter, uniform vs optimised sigma and change."""
    units = result["units"]
    lines = [f"{'parameter':>10} {'unit':>7} {'constant':>11} {'optimized':>11} {'change %':>9}"]
    for p in result["parameters"]:
        lines.append(
            f"{p:>10} {units[p]:>7} {result['sigma_uniform'][p]:11.4f} {result['sigma_optimized'][p]:11.4f} "
            f"{result['change_percent'][p]:9.1f}"
        )
    c = result["criterion"]
    gap = result["gap"]
    lines.append(
        f"criterion {c['name']}({', '.join(c['parameters'])}): {c['value_uniform']:.6g} -> {c['value_optimized']:.6g}; "
        f"lower bound {result['lower_bound'] if result['lower_bound'] is None else format(result['lower_bound'], '.6g')}"
        f" ({result['lower_bound_kind']}); gap "
        + ("n/a" if gap is None else f"{100 * gap:.2f}%")
    )
    lines.append(f"solver: {result['solver_status']}  ({result['wall_time_s']:.2f} s)")
    if result.get("model") == "full":
        if result.get("optimize_direction"):
            lines.append("thrust direction: pitch " + ", ".join(f"{x:.1f}" for x in result["thrust_pitch_deg"])
                         + " deg, yaw " + ", ".join(f"{x:.1f}" for x in result["thrust_yaw_deg"]) + " deg")
        lines.append(f"multistart spread {result['multistart_spread_percent']:.2f} % over {len(result['starts'])} starts")
        lines.append(result["message"])
        if result["kernel"].get("message"):
            lines.append("note: " + result["kernel"]["message"])
    return "\n".join(lines)
