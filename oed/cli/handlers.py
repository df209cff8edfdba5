"""Command handlers: turn the parsed command line into calls of the workflows and print the
terminal summary.  The only code besides :mod:`oed.cli` that reads ``argparse`` results.
Each handler imports the workflows it runs, so that a command's start pays for its own."""

from __future__ import annotations

import math
import sys

from oed.cli.options import (
    ENSEMBLE_METHODS,
    at_least,
    existing_file,
    int_list,
    json_file,
    positive,
)
from oed.parameters import model_parameters, thrust_name
from oed.results import output_dir
from oed.scenario import load_scenario


def resolved_scenario(spec):
    """The scenario ``spec`` with its modelling-error kernel resolved (``kernel = "auto"``:
    calibrated on its orbit or read from the cache, :func:`resolve_kernel`), and the record
    of which kernel it is; the kernel line is printed on stderr."""
    from inference.workflows.auto_kernel import describe_kernel, resolve_kernel

    scenario, record = resolve_kernel(load_scenario(spec), progress=True)
    print(describe_kernel(record), file=sys.stderr)
    return scenario, record


def run_calibrate(args) -> int:
    """Handler of ``thrust-oed calibrate``."""
    from inference.noise.calibration import SEED000_TABLE3
    from inference.workflows.calibrate import calibrate_gp, write_calibration_outputs

    for option, value in (("--hours", args.hours), ("--step", args.step), ("--max-lag", args.max_lag)):
        positive(value, option)
    at_least(args.reference_degree, "--reference-degree", 2)
    if args.degree is not None and not 2 <= args.degree < args.reference_degree:
        raise ValueError(f"--degree: expected 2 <= degree < --reference-degree ({args.reference_degree}), "
                         f"got {args.degree}")
    at_least(args.arcs, "--arcs", 1)
    if args.slow_drag_hours is not None:
        positive(args.slow_drag_hours, "--slow-drag-hours")
    bands = int_list(args.bands, "--bands")
    kinds = _kinds_arg(args.kernel)
    scenario = load_scenario(args.scenario)
    cal = calibrate_gp(
        scenario,
        degree=args.degree,
        reference_degree=args.reference_degree,
        hours=args.hours,
        step_s=args.step,
        max_lag_s=args.max_lag,
        progress=True,
        error=args.error,
        bands_cpr=bands,
        kinds=kinds,
        arcs=args.arcs,
        slow_drag_hours=args.slow_drag_hours,
        band_centres=args.band_centres,
        band_shapes=args.band_shapes,
        mean_bins=args.mean_bins,
    )
    f_orb = scenario.orbit.mean_motion_rad_s / (2 * math.pi)
    files = write_calibration_outputs(cal, args.out, orbit_frequency_hz=f_orb, scenario=scenario,
                                      scenario_kernel=args.scenario_kernel, progress=True)
    kernel = files.pop("scenario_kernel")
    print(f"calibrate {scenario.name}: degree {cal.series.degree} vs {cal.series.reference_degree}, "
          f"{cal.hours:g} h at {cal.step_s:g} s ({cal.series.times_s.size} samples), {cal.runtime_s:.1f} s")
    for f, (ts, tl) in zip(cal.fits, zip(*SEED000_TABLE3.values())):
        print(f"  {f.axis:12s} scale {f.scale_um_s2:6.3f} um/s^2  length {f.length_s:5.1f} s   "
              f"(seed 000 Table 3: {ts:.3f} / {tl:.1f} s)")
    if cal.error == "gravity":
        for axis, b in cal.orbital_band_power(f_orb).items():
            print(f"  {axis:12s} near the orbital frequencies the EQ kernel has {b['eq_over_measured']:.1f}x the "
                  "measured power")
    else:
        print(f"  short kernels {', '.join(cal.kinds)}; low-frequency bands (scale um/s^2, radial / along-track / "
              "cross-track):")
        for f, L, sc in cal.bands:
            print(f"    {f:g} cpr (length {L:.0f} s): " + " / ".join(f"{x:.3f}" for x in sc))
    print(f"fitted kernel ({cal.fitted_on_text(scenario)}; it holds on that orbit and arc):")
    print(cal.toml_snippet().rstrip())
    if kernel["kind"] == "empirical":
        how = "read from the cache" if kernel["cached"] else f"calibrated now in {kernel['calibration_s']:.1f} s"
        print(f"scenario_calibrated.toml: kernel = \"empirical\", the covariance of this orbit's own calibration "
              f"arcs ({kernel['calibration']['arcs']} arcs of {kernel['calibration']['hours']:g} h; {how}; "
              f"hash {kernel['hash']}; {kernel['error_series']}); --scenario-kernel fitted writes the fitted kernel")
    else:
        print("scenario_calibrated.toml: the fitted kernel above; off that orbit and arc its error bar is not "
              "calibrated (the default --scenario-kernel empirical is)")
    for p in files.values():
        print(f"  wrote {p}")
    return 0


def _kinds_arg(text: str):
    if text == "auto":
        return "auto"
    kinds = tuple(x.strip() for x in str(text).split(","))
    if len(kinds) != 3 or any(k not in ("eq", "deq") for k in kinds):
        raise ValueError("--kernel: expected 'auto' or three of eq/deq separated by commas (radial,along-track,"
                         f"cross-track), got {text!r}")
    return kinds


def run_demo(args) -> int:
    """Handler of ``thrust-oed demo``."""
    from inference.workflows.demo import demo
    from inference.workflows.headline import verdict_exit_status

    at_least(args.ensemble, "--ensemble", 2)
    at_least(args.seed, "--seed", 0)
    res = demo(args.scenario, out=args.out, ensemble_size=args.ensemble, seed=args.seed, force=args.force)
    return verdict_exit_status(*res["verdict"].values())


def _read(args, scenario):
    """The measurement file of ``infer`` / ``diagnose`` with ``--frame``, ``--time-system``, ``--satellite``."""
    from oed.measurements import read_measurements

    return read_measurements(args.measurements, scenario, frame=args.frame, time_system=args.time_system,
                             satellite=args.satellite)


def _start_compiles(scenario, methods, degree=None) -> None:
    """When the kernel of ``scenario`` is calibrated now (:func:`inference.workflows.auto_kernel.needs_calibration`),
    start the background build of the dynamics ``methods`` need first
    (:func:`inference.dynamics.precompile.start_compiles`): on a cold cache the compiler then runs
    beside the calibration instead of after it."""
    from inference.dynamics.precompile import start_compiles
    from inference.workflows.auto_kernel import needs_calibration

    if needs_calibration(scenario):
        start_compiles(scenario, methods, degree=degree)


def _method_of(scenario, method, ensemble_options=()) -> str:
    from inference.estimation.methods import resolve_method

    return resolve_method(scenario, method, ensemble_options)


def _method(given, scenario, ensemble_options=()) -> str:
    """``--method`` as given, else the scenario's default given the ensemble options
    (:func:`inference.estimation.methods.default_method`), announced."""
    from inference.estimation.methods import default_method

    if given is not None:
        return given
    name, why = default_method(scenario, ensemble_options)
    print(f"method: {name} ({why})")
    return name


def run_infer(args) -> int:
    """Handler of ``thrust-oed infer``: writes posterior.json, posterior_ensemble.csv,
    fitted_trajectory.oem and the figures into ``--out``; exit status 1 when the verdict is
    FAILED."""
    from inference.estimation.methods import infer
    from inference.estimation.settings import check_ensemble_size
    from inference.estimation.outliers import worst_fixes
    from inference.workflows.headline import accelerations, thrust_headline, verdict_exit_status
    from inference.workflows.plots import write_figures

    ensemble_options = [o for o, v in (("--ensemble", args.ensemble), ("--chunk", args.chunk)) if v is not None]
    if args.method is not None and args.method not in ENSEMBLE_METHODS and ensemble_options:
        raise ValueError(f"{ensemble_options[0]}: only for the ensemble methods ({', '.join(ENSEMBLE_METHODS)}); "
                         f"--method {args.method} is a Gauss-Newton fit without an ensemble")
    if args.ensemble is not None and args.ensemble < 2:
        raise ValueError(f"--ensemble: an ensemble needs at least 2 members, got {args.ensemble}")
    if args.iterations < 1:
        raise ValueError(f"--iterations: expected at least 1, got {args.iterations}")
    if args.seed is not None and args.seed < 0:
        raise ValueError(f"--seed: expected a non-negative integer, got {args.seed}")
    if args.outlier_sigma is not None:
        positive(args.outlier_sigma, "--outlier-sigma")
    truth = _truth_values(args.truth) if args.truth else None
    scenario = load_scenario(args.scenario)
    _start_compiles(scenario, [_method_of(scenario, args.method, ensemble_options)], args.degree)
    scenario, kernel = resolved_scenario(scenario)
    args.method = _method(args.method, scenario, ensemble_options)
    meas = _read(args, scenario)
    if args.method in ENSEMBLE_METHODS:  # the floor under the option's name (the estimation layer checks it too)
        check_ensemble_size(args.ensemble or scenario.inference.ensemble_size, 3 * meas.times_s.size,
                            len(scenario.model_parameters.estimated().names), force=args.force, option="--ensemble")
    post = infer(scenario, meas, ensemble_size=args.ensemble, seed=args.seed, method=args.method,
                 progress=not args.no_progress, degree=args.degree, step_s=args.step,
                 chunk_size=args.chunk, iterations=args.iterations, force=args.force,
                 outliers="reject" if args.reject_outliers else None, outlier_sigma=args.outlier_sigma)
    post.extra["kernel"] = kernel
    out = output_dir(args.out)
    files = post.write(out)
    files.update(_write_trajectory(post, scenario, out))
    files.update(write_figures(post, out, truth=truth, sigma_m=scenario.measurements.sigma_m,
                               segments_s=scenario.maneuver.segments_s))
    n_it = post.extra.get("iterations")
    how = (f"Gauss-Newton, {n_it} iteration{'s' * (n_it != 1)}" if post.ensemble_size is None
           else f"{post.ensemble_size} members")
    print(f"infer {scenario.name} ({post.method}): {how}, {post.measurement_count} measurements, "
          f"seed {post.seed}, {post.wall_time_s:.1f} s")
    if post.extra.get("forced"):
        print(f"warning: {post.extra['forced']}", file=sys.stderr)
    print("\n".join(thrust_headline(scenario, accelerations(post.parameters, post.estimate), post.verdict,
                                    post.prior.get("summary"), worst=worst_fixes(post.outliers))))
    if post.extra.get("common_thrust"):
        print(f"  {post.extra['common_thrust']['message']}")
    _print_outliers(post.outliers)
    for p in files.values():
        print(f"  wrote {p}")
    return verdict_exit_status(post.verdict)


def _print_outliers(o) -> None:
    """The fixes flagged by the outlier screen and those removed before the final fit."""
    if not o:
        return
    fmt = lambda fs: ", ".join(f"{f['line']} ({f['sigma']:.3g} sigma)" for f in fs)  # noqa: E731
    if o["rejected"]:
        print(f"  rejected {len(o['rejected'])} fix(es) above {o['threshold_sigma']:g} sigma and refitted "
              f"({o['refits']} refit(s)): {fmt(o['rejected'])}")
    if o["flagged"]:
        hint = "" if o["action"] == "reject" else "; --reject-outliers removes them and refits"
        print(f"warning: {len(o['flagged'])} fix(es) above {o['threshold_sigma']:g} sigma ({o['metric']}): "
              f"{fmt(o['flagged'])}{hint}")


def _write_trajectory(post, scenario, out) -> dict:
    """``fitted_trajectory.oem``: the fitted states at the measurement times with covariance."""
    from oed.measurements import write_trajectory_oem

    tr = post.trajectory
    if not tr:
        return {}
    path = write_trajectory_oem(out / "fitted_trajectory.oem", tr["times_s"], tr["states"], tr["covariance"],
                                scenario.orbit.epoch, object_name=scenario.name,
                                comment=f"thrust-oed {post.method} fit; covariance S P S^T of the parameter posterior")
    return {"trajectory_oem": path}


def _truth_values(path) -> dict:
    """True values for the figures from ``--truth truth.json`` (of ``thrust-oed simulate``):
    drawn only when a truth file is given, never from the scenario's planned thrust."""
    t = json_file(path, "--truth")
    if not isinstance(t, dict) or not {"true_acceleration_um_s2", "initial_state"} & set(t):
        raise ValueError(f"--truth: {path} is not a truth.json of `thrust-oed simulate`")
    truth: dict = {}
    if "true_mean_along_track_drag_um_s2" in t:
        truth["drag"] = float(t["true_mean_along_track_drag_um_s2"])
    if "true_acceleration_um_s2" in t:
        truth.update({thrust_name(k): float(a) for k, a in enumerate(t["true_acceleration_um_s2"])})
    if "initial_state" in t:
        x = list(t["initial_state"]["position_m"]) + list(t["initial_state"]["velocity_m_s"])
        truth.update(dict(zip(model_parameters(0).names[:6], x)))
    return truth


def run_montecarlo(args) -> int:
    """Handler of ``thrust-oed montecarlo``: exit status 1 when a sample failed."""
    from inference.workflows.campaign import check_executor
    from inference.workflows.montecarlo import montecarlo

    at_least(args.samples, "--samples", 1)
    at_least(args.ensemble, "--ensemble", 2)
    at_least(args.seed, "--seed", 0)
    at_least(args.workers, "--workers", 1)
    if args.ensemble is not None and args.method is not None and args.method not in ENSEMBLE_METHODS:
        raise ValueError(f"--ensemble: only for the ensemble methods ({', '.join(ENSEMBLE_METHODS)}); "
                         f"--method {args.method} is a Gauss-Newton fit without an ensemble")
    check_executor(args.executor)
    sched = json_file(args.schedule, "--schedule") if args.schedule else None
    if sched is not None and not isinstance(sched, dict):
        raise ValueError(f"--schedule: {args.schedule} is not a result.json of `thrust-oed schedule`")
    ensemble_options = ["--ensemble"] if args.ensemble is not None else []
    scenario = load_scenario(args.scenario)
    _start_compiles(scenario, [_method_of(scenario, args.method, ensemble_options)])
    scenario, _ = resolved_scenario(scenario)
    args.method = _method(args.method, scenario, ensemble_options)
    res = montecarlo(scenario, variant=args.variant, samples=args.samples, out=args.out,
                     ensemble_size=args.ensemble, seed=args.seed, executor=args.executor, workers=args.workers,
                     method=args.method, schedule=sched, force=args.force)
    s = res["summary"]
    print(f"montecarlo {res['variant']} ({s.get('count', 0)} of {res['samples_requested']} samples, "
          f"{res['computed_now']} computed now, {res['reused']} resumed) -> {args.out}/montecarlo.json")
    if s.get("count"):
        print(f"normalised error: mean {s['mean']:+.3f}, std {s['std']:.3f} (seed 000: {res['seed000']['mean']:+.3f}, "
              f"{res['seed000']['std']:.3f}); coverage 1/2/3 sigma "
              + ", ".join(f"{s['coverage'][k]:.3f}" for k in ('1sigma', '2sigma', '3sigma')))
    if s.get("count", 0) > 1:
        print("95 % intervals: mean [{:+.3f}, {:+.3f}], std [{:.3f}, {:.3f}] (chi^2 with {} dof)".format(
            *s["mean_interval_95"], *s["std_interval_95"], s["count"] - 1))
    if res["thrust_sigma_median_um_s2"] is not None:
        craft = scenario.spacecraft
        sa = res["thrust_sigma_median_um_s2"]
        print(f"thrust sigma over the samples: median {sa:.3g} um/s^2 = {craft.thrust_mN(0.0, sa)[1]:.3g} mN "
              f"(m = {craft.mass_kg:g} kg)")
    if res["verdicts"]:
        print("verdicts of the samples: " + ", ".join(f"{n} {k}" for k, n in sorted(res["verdicts"].items())))
    if res["failed"]:
        first = next(iter(res["failure_reasons"]))
        print(f"failed samples (id: seed): {res['failed']}; sample {first}: {res['failure_reasons'][first]} "
              f"(tracebacks in {args.out}/campaign/failed/)", file=sys.stderr)
        return 1
    return 0


def run_simulate(args) -> int:
    """Handler of ``thrust-oed simulate``."""
    from inference.truth.io import load_times_file, write_truth_outputs
    from inference.truth.simulate import simulate_truth

    at_least(args.seed, "--seed", 0)
    option, sched = ("--schedule", args.schedule) if args.schedule else ("--times", args.times)
    if sched:
        existing_file(sched, option)
    scenario = load_scenario(args.scenario)
    times = load_times_file(sched, scenario) if sched else None
    truth = simulate_truth(scenario, times_s=times, seed=args.seed)
    files = write_truth_outputs(truth, args.out)
    print(
        f"simulate {scenario.name}: {truth.times_s.size} measurements over {truth.duration_s / 3600:.3g} h, "
        f"sigma {truth.noise_sigma_m:.4g} m/axis, seed {truth.seed}; "
        f"true mean along-track drag {truth.mean_along_track_drag_um_s2:.3f} um/s^2; "
        f"propagation {truth.runtime_s:.1f} s"
    )
    for p in files.values():
        print(f"  wrote {p}")
    return 0


def run_verify(args) -> int:
    """Handler of ``thrust-oed verify`` (``--model full``: :func:`_verify_full`)."""
    from inference.workflows.headline import verdict_exit_status
    from inference.workflows.verify import format_verify, verify

    at_least(args.ensemble, "--ensemble", 2)
    at_least(args.seed, "--seed", 0)
    sched = json_file(args.schedule, "--schedule") if args.schedule else None
    if sched is not None and not isinstance(sched, dict):
        raise ValueError(f"--schedule: {args.schedule} is not a result.json of `thrust-oed schedule`")
    if args.model == "full":
        return _verify_full(args, sched)
    for option, value in (("--draws", args.draws), ("--ensemble-draws", args.ensemble_draws),
                          ("--executor", args.executor)):
        if value is not None:
            raise ValueError(f"{option}: only with --model full (the cw check runs one ensemble per schedule)")
    from inference.workflows.headline import verify_headline

    scenario = load_scenario(args.scenario)
    res = verify(scenario, schedule_result=sched, out=args.out, ensemble_size=args.ensemble or 5000,
                 seed=args.seed, force=args.force)
    print(f"verify {res['scenario']} ({res['ensemble_size']} members) -> {args.out}/verify.json  [um/s^2]")
    print(format_verify(res))
    print("\n".join(verify_headline(scenario, res)))
    return verdict_exit_status(*res["verdict"].values())


def _verify_full(args, sched) -> int:
    """``thrust-oed verify SCENARIO --model full``: exit status 1 with the warnings when a
    predicted/inferred ratio leaves the band or a draw failed."""
    from inference.workflows.campaign import check_executor
    from inference.workflows.verify_full import (
        format_verify_full,
        schedule_layout,
        verify_full,
    )

    draws = 20 if args.draws is None else at_least(args.draws, "--draws", 2)
    ens = 3 if args.ensemble_draws is None else at_least(args.ensemble_draws, "--ensemble-draws", 0)
    if ens > draws:
        raise ValueError(f"--ensemble-draws: expected at most --draws ({draws}), got {ens}")
    executor = args.executor or "serial"
    check_executor(executor)
    scenario, _ = resolved_scenario(args.scenario)
    if sched is not None:
        try:
            schedule_layout(scenario, sched)
        except ValueError as exc:
            raise ValueError(f"--schedule: {args.schedule}: {exc}") from None
    res = verify_full(scenario, schedule_result=sched, out=args.out, draws=draws, ensemble_draws=ens,
                      ensemble_size=args.ensemble or 1000, seed=args.seed, executor=executor, force=args.force)
    print(f"verify --model full {res['scenario']} ({res['draws']} draws, {res['computed_now']} computed now, "
          f"{res['reused']} resumed; ensemble {res['ensemble_size']} members on {res['ensemble_draws']}) "
          f"-> {args.out}/verify_full.json  [um/s^2]")
    print(format_verify_full(res))
    for w in res["warnings"]:
        print(f"warning: {w}", file=sys.stderr)
    return 0 if res["ok"] else 1
