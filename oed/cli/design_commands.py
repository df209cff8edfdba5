"""Sub-commands of ``thrust-oed`` provided by the designer package."""

from __future__ import annotations

import sys

from oed.cli.options import INFERENCE_METHODS, at_least, method, name_list
from oed.scenario import CRITERIA, DESIGN_MODELS, OPTIMIZE


def _schedule(args) -> int:
    from oed.design.schedule import format_table, schedule
    from oed.scenario import load_scenario

    params = name_list(args.parameters, "--parameters")
    at_least(args.seed, "--seed", 0)
    at_least(args.multistart, "--multistart", 0)
    sc = load_scenario(args.scenario)
    kind = args.model or sc.design.model
    model = None
    if kind == "full":
        from inference.information.design import full_model
        from oed.cli.handlers import _start_compiles, resolved_scenario

        _start_compiles(sc, ["linearized"])  # the variational step builds while the kernel is calibrated
        sc, record = resolved_scenario(sc)
        from inference.information.dense import dense_model_refusal

        refusal = dense_model_refusal(sc)
        if refusal:
            return _predict_campaign(sc, record, refusal, args.out)
        print(f"building the full-dynamics model of {sc.name} (variational equations, GP covariance) ...",
              file=sys.stderr)
        model = full_model(sc)
        model.kernel["resolved"] = record
        note = model.kernel.get("message")
        if note:
            print(f"note: {note}", file=sys.stderr)
    elif args.direction:
        raise ValueError("--direction: thrust-direction design needs the full-dynamics model (--model full)")
    result = schedule(sc, out=args.out, criterion=args.criterion, parameters=params,
                      optimize=args.optimize, seed=args.seed, multistart=args.multistart,
                      figures=not args.no_figures, model=model, optimize_direction=args.direction or None,
                      progress=model is not None)
    print(f"scenario {result['scenario']}: optimised {result['optimize']} on the {kind} model -> {args.out}/result.json")
    print(format_table(result))
    if not result["success"]:
        print(f"warning: the optimiser did not converge: {result['solver_status']}", file=sys.stderr)
        return 1
    return 0


def _predict_campaign(sc, record, refusal: str, out) -> int:
    """``schedule --model full`` on an arc too long for the dense model: the plan's predicted
    posterior on the chained covariance the fit uses (not an optimisation)."""
    import time

    from inference.information.chained_prediction import predict_chained
    from inference.information.design import kernel_note
    from oed.parameters import parameter_unit
    from oed.results import output_dir, write_json

    print(f"note: {refusal.split('; arcs up to')[0]}.", file=sys.stderr)
    print(f"note: predicting {sc.name}'s plan on the chained modelling-error covariance that `infer` uses "
          "(linear in the arc); measurement times and firings are NOT optimised on an arc this long",
          file=sys.stderr)
    t0 = time.perf_counter()
    pred = predict_chained(sc)
    folder = output_dir(out)
    result = {
        "scenario": sc.name, "model": "full-chained", "optimized": False, "success": True,
        "message": "predicted, not optimised: the dense full model does not fit in memory on this arc",
        "kernel": {**kernel_note(sc), "resolved": record},
        "parameters": [n for n in pred["parameters"] if n in pred["sigma"]],
        "units": {n: parameter_unit(n) for n in pred["sigma"]},
        "sigma_predicted": pred["sigma"], "prior_sigma": pred["prior_sigma"],
        "measurement_times_s": pred["measurement_times_s"], "measurements": pred["measurements"],
        "segments_h": sc.maneuver.segments_h, "modelling_error_covariance": {
            "representation": pred["representation"], "chunks": pred["chunks"]},
        "covariance": pred["covariance"], "wall_time_s": time.perf_counter() - t0,
    }
    write_json(folder / "result.json", result)
    print(f"scenario {sc.name}: predicted the plan on the full model (chained covariance, {pred['chunks']} chunks, "
          f"{pred['measurements']} fixes, {result['wall_time_s']:.0f} s) -> {folder}/result.json")
    print(f"{'parameter':>10s} {'unit':>7s} {'prior':>11s} {'predicted':>11s}")
    for n in result["parameters"]:
        print(f"{n:>10s} {result['units'][n]:>7s} {pred['prior_sigma'][n]:11.4g} {pred['sigma'][n]:11.4g}")
    return 0


def _scenarios(args) -> int:
    from oed.scenario import BUILTIN_SCENARIOS, builtin_toml, load_scenario

    if args.name:
        if args.name not in BUILTIN_SCENARIOS:
            raise ValueError(f"NAME: {args.name} is not a built-in scenario (built-ins: {', '.join(BUILTIN_SCENARIOS)}); "
                             f"'thrust-oed scenarios NAME' prints a built-in as TOML to start your own")
        print(builtin_toml(args.name).strip())
        return 0
    for name in BUILTIN_SCENARIOS:
        sc = load_scenario(name)
        segs = sc.maneuver.segments_h
        if len(segs) <= 3:
            firing = f"segments {list(map(list, segs))} h"
        else:  # a campaign: its pattern, not every firing
            lengths = sorted({round(b - a, 3) for a, b in segs})
            firing = (f"{len(segs)} firings of {'/'.join(f'{x:g}' for x in lengths)} h, "
                      f"from {segs[0][0]:.2f} h to {segs[-1][1]:.2f} h")
        print(f"{name:18s} T = {sc.maneuver.duration_h:g} h, {firing}, {sc.measurement_count} measurements")
    return 0


def _trade(args) -> int:
    from inference.workflows.trade import trade

    params = name_list(args.parameters, "--parameters")
    at_least(args.seed, "--seed", 0)
    at_least(args.ensemble, "--ensemble", 2)
    res = trade(args.scenario, args.vary, out=args.out, optimize=args.optimize, parameters=params,
                infer=args.infer, ensemble_size=args.ensemble, seed=args.seed, method=args.method, model=args.model)
    note = res.get("kernel", {}).get("message")
    if note:
        print(f"note: {note}", file=sys.stderr)
    print(f"trade of {res['key']} for {res['scenario']} -> {args.out}/trade.json  ("
          + ", ".join(f"{k} {t:.1f} s" for k, t in res["timings_s"].items()) + ")")
    for kind, fits in res["power_law"].items():
        for p, fit in fits.items():
            print(f"  {kind:16s} {p:5s} sigma ~ x^{fit['exponent']:+.3f}  (R^2 = {fit['r2']:.3f})")
    return 0


def register(sub) -> None:
    p = sub.add_parser(
        "schedule",
        help="optimise measurement times and/or thrust-segment timing (seed 001)",
        description="Minimise the posterior uncertainty of the thrust (seed 001, Eqs. 6-7) over the "
        "measurement times and/or the thrust-segment timing, with a certified lower bound.",
    )
    p.add_argument("scenario", help="scenario TOML file or built-in name (see `thrust-oed scenarios`)")
    p.add_argument("--criterion", choices=CRITERIA, help="A (trace), D (log det) or variance (one parameter)")
    p.add_argument("--parameters", help="comma-separated parameters the criterion covers (default: all thrust "
                   "segments), e.g. a2")
    p.add_argument("--optimize", choices=OPTIMIZE, help="what to optimise (default: the scenario's design.optimize)")
    p.add_argument("--model", choices=DESIGN_MODELS, help="cw: the analytic Clohessy-Wiltshire model with white "
                   "GPS noise (seed 001); full: the full dynamics with the scenario's Gaussian-process modelling "
                   "error (default: design.model)")
    p.add_argument("--direction", action="store_true", help="also choose each segment's thrust pitch and yaw "
                   "(--model full; within design.max_off_axis_deg)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random multistarts")
    p.add_argument("--multistart", type=int, help="number of random starts (default: design.multistart)")
    p.add_argument("--no-figures", action="store_true", help="write result.json only")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(handler=_schedule)

    t = sub.add_parser(
        "trade",
        help="sweep a scenario quantity and fit sigma ~ x^k (seed 000, Figs. 11-13)",
        description="Sweep one scenario key (maneuver.duration_h, measurements.count, measurements.interval_min, "
        "maneuver.segments, orbit.altitude_km, measurements.sigma_m, measurements.min_spacing_min, "
        "maneuver.true_acceleration_um_s2, ...) with the analytic model and fit a power law on log-log axes.",
    )
    t.add_argument("scenario", help="scenario TOML file or built-in name")
    t.add_argument("--vary", required=True, metavar="KEY=V1,V2,...", help="the key and its values")
    t.add_argument("--optimize", action="store_true", help="also optimise the schedule at every point")
    t.add_argument("--parameters", help="comma-separated parameters to report (default: drag and thrusts)")
    t.add_argument("--model", choices=DESIGN_MODELS, default="cw", help="full: also the full-dynamics model's "
                   "sigma at the uniform schedule (the scenario's GP modelling error; seconds per point), fitted "
                   "as sigma_full (default cw: the analytic model only)")
    t.add_argument("--infer", action="store_true", help="also run the full inference on brahe data at every point")
    t.add_argument("--ensemble", type=int, default=1000, help="ensemble size with --infer (default 1000)")
    t.add_argument("--seed", type=int, default=0, help="truth and ensemble seed with --infer")
    t.add_argument("--method", type=method, default=None, choices=INFERENCE_METHODS,
                   help="inference method with --infer (default: linearized with the empirical modelling-error "
                   "covariance, else ensemble, seed 000's; as infer)")
    t.add_argument("--out", required=True, help="output folder")
    t.set_defaults(handler=_trade)

    q = sub.add_parser("scenarios", help="list the built-in scenarios or print one as TOML")
    q.add_argument("name", nargs="?", help="print this built-in scenario as TOML")
    q.set_defaults(handler=_scenarios)
