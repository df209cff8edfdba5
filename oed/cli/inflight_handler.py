"""The handlers of ``thrust-oed update`` and ``thrust-oed replan`` (in flight, downlink by downlink)."""

from __future__ import annotations

import sys
from pathlib import Path

from inference.estimation.sequential import STATE_FILE, ChainState
from inference.workflows.headline import verdict_exit_status
from inference.workflows.inflight import merge_downlink, update
from oed.cli.handlers import _read, resolved_scenario
from oed.cli.options import at_least, positive
from oed.results import output_dir, write_json
from oed.scenario import load_scenario

__all__ = ["run_update", "run_replan"]


def _state(args, spec, restart: bool = False):
    state_path = Path(args.out) / STATE_FILE
    state = None if restart or not state_path.exists() else ChainState.load(state_path)
    if state is not None and state.scenario != spec.name:
        raise ValueError(f"--out: {args.out} holds the in-flight state of scenario {state.scenario!r}, not "
                         f"{spec.name!r} (another --out, or --restart to start again from this downlink)")
    return state


def _update(args, spec, scenario, state, meas) -> tuple:
    result = update(scenario, meas, state=state, target_sigma_um_s2=args.target)
    out = output_dir(args.out)
    files = result.write(out)
    d, p = result.downlink, result.prediction
    rep = f", {d['repeated_fixes']} already used" if d["repeated_fixes"] else ""
    print(f"update {scenario.name}: {d['new_fixes']} new fixes{rep}, {d['fixes_so_far']} so far to "
          f"{d['last_fix_h']:.2f} h, {result.timings_s['total_s']:.1f} s")
    for n in p["thrusts"]:
        mean, sigma = result.posterior.estimate(n)
        print(f"  {n} = {mean:.4f} +/- {sigma:.4f} um/s^2 now; {p['sigma_final'][n]:.4f} at the end of the plan "
              f"({p['end_s'] / 3600.0:g} h)")
    print(f"  verdict: {result.posterior.verdict['level']}: {result.posterior.verdict['message']}")
    flagged = d["flagged_new_fixes"]
    if flagged:
        worst = max(flagged, key=lambda f: f["sigma"])
        print(f"  warning: {len(flagged)} new fix{'es' * (len(flagged) > 1)} beyond {scenario.inference.outlier_sigma:g} "
              f"sigma after the update (kept; worst at {worst['time_h']:.3f} h, {worst['sigma']:.1f} sigma): a glitch, "
              "or an effect the model misses (thrust-oed diagnose)", file=sys.stderr)
    print(f"  {result.target['answer']}")
    return result, files


def run_update(args) -> int:
    """``thrust-oed update SCENARIO DATA --out DIR``: exit status 1 when the fit's verdict is FAILED."""
    if args.target is not None:
        positive(args.target, "--target")
    spec = load_scenario(args.scenario)
    state = _state(args, spec, args.restart)
    meas = _read(args, spec)
    scenario, _ = resolved_scenario(spec)
    result, files = _update(args, spec, scenario, state, meas)
    for f in files.values():
        print(f"  wrote {f}")
    return verdict_exit_status(result.posterior.verdict)


def run_replan(args) -> int:
    """``thrust-oed replan SCENARIO DATA --out DIR``: exit status 1 when the fit's verdict is FAILED."""
    from inference.workflows.replan import replan

    if args.target is not None:
        positive(args.target, "--target")
    if args.budget is not None:
        at_least(args.budget, "--budget", 0)
    spec = load_scenario(args.scenario)
    state = _state(args, spec)
    meas = _read(args, spec)
    scenario, _ = resolved_scenario(spec)
    status, files = 0, {}
    try:
        fresh = state is None or merge_downlink(state, meas, spec.maneuver.duration_s)[1] > 0
    except ValueError as exc:
        if "nothing new" not in str(exc):
            raise
        fresh = False
    if fresh:
        result, files = _update(args, spec, scenario, state, meas)
        state, status = result.state, verdict_exit_status(result.posterior.verdict)
    else:
        print(f"replan {scenario.name}: DATA brings nothing new; from the state of {len(state.times_s)} fixes to "
              f"{state.times_s[-1] / 3600.0:.2f} h")
    plan = replan(scenario, state, target_sigma_um_s2=args.target, budget_fixes=args.budget)
    out = output_dir(args.out)
    best = next((c for c in plan["candidates"] if c["name"] == plan["best"]), None)
    record = {**plan, "scenario": scenario.name,
              "candidates": [{k: v for k, v in c.items() if k != "times_s"} for c in plan["candidates"]]}
    if best is not None:
        record["plan"] = {"name": best["name"], "measurement_times_s": best["times_s"],
                          "segments_h": best["segments_h"] or [list(s) for s in scenario.maneuver.segments_h]}
    files["replan"] = write_json(out / "replan.json", record)
    print(f"replan {scenario.name} from {plan['last_fix_h']:.2f} h ({len(plan['candidates'])} candidate plans, "
          f"{plan['wall_time_s']:.1f} s):")
    for c in plan["candidates"]:
        worst = max(c["sigma_final"], key=c["sigma_final"].get) if c["sigma_final"] else None
        text = f"{worst} {c['sigma_final'][worst]:.4f}" if worst else ""
        print(f"  {c['name']:32s} {c['fixes']:6d} fixes  largest final sigma {text} um/s^2")
    print(f"  {plan['answer']}")
    for f in files.values():
        print(f"  wrote {f}")
    return status
