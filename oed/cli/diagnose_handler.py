"""The handler of ``thrust-oed diagnose`` (its own module: :mod:`oed.cli.handlers` keeps the
other commands' handlers under the project's module size)."""

from __future__ import annotations

from inference.workflows.diagnose import DiagnosisSettings, diagnose
from inference.workflows.diagnose.plan import plan
from inference.workflows.headline import verdict_exit_status
from inference.workflows.montecarlo import scheduled_raw
from oed.cli.handlers import _read, _start_compiles, resolved_scenario
from oed.cli.options import existing_file, json_file, positive
from oed.parameters import is_thrust
from oed.results import output_dir
from oed.scenario import load_scenario, scenario_from_dict

__all__ = ["run_diagnose"]


def run_diagnose(args) -> int:
    """``thrust-oed diagnose SCENARIO MEASUREMENTS --out DIR`` or ``thrust-oed diagnose
    SCENARIO --plan [--schedule RESULT_JSON]``; exit status 1 when the final fit's verdict is
    FAILED, else 3 when the gap stays open."""
    from inference.estimation.priors import prior_provenance, prior_spec
    from inference.estimation.verdicts import posterior_verdict
    from inference.workflows.diagnose.report import (
        ambiguity_thrust_lines,
        format_detectability,
        status_line,
        write_plan,
    )
    from inference.workflows.headline import thrust_headline

    positive(args.step, "--step")
    scenario = load_scenario(args.scenario)
    settings = DiagnosisSettings(alpha=args.alpha, max_steps=args.max_steps, keep_significant=args.keep_significant,
                                 candidates=_candidates(scenario, args.exclude))  # checks alpha, max_steps, names
    if args.plan and args.measurements is not None:
        raise ValueError("MEASUREMENTS: not with --plan (the plan needs no data)")
    if not args.plan:  # the options checked before any work; then the model builds while the kernel is calibrated
        if args.schedule:
            raise ValueError("--schedule: only with --plan (the measurements carry their own times)")
        if args.measurements is None or args.out is None:
            raise ValueError("MEASUREMENTS and --out: both required without --plan")
        existing_file(args.measurements, "MEASUREMENTS")
        _start_compiles(scenario, ["diagnose"], degree=args.degree)
    scenario, _ = resolved_scenario(scenario)
    if args.plan:
        if args.schedule:
            scenario = scenario_from_dict(scheduled_raw(scenario, json_file(args.schedule, "--schedule")),
                                          source=f"{scenario.name} with {args.schedule}")
        res = plan(scenario, settings=settings, degree=args.degree, step_s=args.step)
        print(f"diagnose --plan {scenario.name}: {res['measurements']} measurements over {res['duration_h']:.3g} h, "
              f"thrust sigma " + ", ".join(f"{q} {v:.3g} um/s^2" for q, v in res["thrust_sigma_um_s2"].items())
              + f" ({res['runtime_s']:.1f} s)")
        print(format_detectability(res["detectability"], res["alpha"], res["power"]))
        if args.out:
            write_plan(res, output_dir(args.out))
        return 0
    meas = _read(args, scenario)
    true = scenario.maneuver.true_acceleration_um_s2 if getattr(args, "truth_thrust", False) else None
    out = args.out  # created by diagnose's outputs, after the data gate
    result, _ = diagnose(scenario, meas.times_s, meas.positions_m, out, settings=settings,
                         covariance_m2=meas.covariance_m2, degree=args.degree, step_s=args.step,
                         true_thrust_um_s2=true, verbose=True, source=str(args.measurements))
    print(format_detectability(result["detectability"], result["alpha"], result["power"]))
    named = ", ".join(result["named_effects"]) or "none"
    print(f"named effects: {named}; unexplained: {', '.join(result['unexplained']) or 'none'}; final model: "
          f"base{''.join(' + ' + n for n in result['final_model'])}; gap chi2/dof: "
          f"{' -> '.join(f'{g:.3f}' for g in result['gap'])} "
          f"(bounds {result['gap_bounds'][0]:.3f}..{result['gap_bounds'][1]:.3f}); {status_line(result)}; wrote {out}")
    final = result["gap_details"][-1]
    verdict = posterior_verdict("diagnose", fit_chi2=(final["chi2"], final["dof"]))
    est = {n: (d["value"], d["sigma"]) for n, d in result["final_parameters"].items() if n == "drag" or is_thrust(n)}
    prior = prior_provenance(scenario, prior_spec(scenario, meas.times_s, meas.positions_m))["summary"]
    print(f"the final model (base{''.join(' + ' + n for n in result['final_model'])}):")
    print("\n".join(thrust_headline(scenario, est, verdict, prior + " (uniform ones as Gaussian pseudo-observations)")))
    for line in ambiguity_thrust_lines(result):
        print(line)
    return verdict_exit_status(verdict) or result["exit_status"]


def _candidates(scenario, exclude) -> tuple[str, ...] | None:
    """``diagnose``'s candidates without the ``--exclude`` ones (``None``: every default one)."""
    from inference.dynamics.effects import check_effect_names
    from inference.workflows.diagnose import default_candidates

    names = [n.strip() for item in exclude for n in item.split(",") if n.strip()]
    if not names:
        return None
    try:
        out = check_effect_names(names)
    except ValueError as e:
        raise ValueError(f"--exclude: {e}") from None
    keep = tuple(n for n in default_candidates(scenario) if n not in out)
    if not keep:
        raise ValueError("--exclude: expected at least one candidate effect left to screen")
    return keep
