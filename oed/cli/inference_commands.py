"""Sub-commands of ``thrust-oed`` provided by the inference package.

Each ``add_*`` function declares its arguments; the handler imports the heavy modules
only when the command runs.
"""

from __future__ import annotations

from oed.cli.options import INFERENCE_METHODS, METHOD_ALIASES, method
from oed.scenario import DESIGN_MODELS

_ALIASES = ", ".join(f"{a} = {m}" for a, m in METHOD_ALIASES.items())
_FORCE = ("run an ensemble below its size floor max(d + 3, 10 p) (d: 3 per fix, p: parameters), which is refused "
          "otherwise: below it the NIS check does not exist and the sigma comes out too small")


def _handler(name: str, module: str = "handlers"):
    """The handler ``oed.cli.<module>.<name>``, imported when the command runs."""

    def run(args) -> int:
        import importlib

        return getattr(importlib.import_module(f"oed.cli.{module}"), name)(args)

    run.__name__ = name
    return run


def add_simulate(sub) -> None:
    p = sub.add_parser(
        "simulate",
        help="simulate GPS position measurements with the high-fidelity brahe truth model",
        description="Propagate the scenario with brahe (JGM-3 70x70, NRLMSISE-00, SRP with eclipses, Sun, "
        "Moon, the thrust along h x r; seed 000 Section 4) and write noisy GCRF positions "
        "(measurements.csv, measurements.oem), truth.json (incl. the true along-track-averaged drag) "
        "and truth.png.",
    )
    p.add_argument("scenario", metavar="SCENARIO", help="scenario TOML file or built-in name")
    group = p.add_mutually_exclusive_group()
    group.add_argument(
        "--schedule",
        metavar="FILE",
        help="measurement times: a result.json with 'measurement_times_s', or a text file of times in s "
        "(default: the scenario's uniform schedule)",
    )
    group.add_argument("--times", metavar="FILE", help="alias of --schedule")
    p.add_argument("--seed", type=int, default=None, help="noise seed (default: the scenario's truth.seed)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.set_defaults(handler=_handler("run_simulate"))


def add_calibrate(sub) -> None:
    p = sub.add_parser(
        "calibrate",
        help="fit the Gaussian-process kernels of the modelling error (seed 000 Sections 5-6)",
        description="Propagate a nearby orbit with brahe (degree-70 gravity), compute the acceleration error of "
        "a degree-N field against degree 70 along it in radial / along-track / cross-track, and fit the "
        "exponentiated-quadratic kernel (Eq. 10 of seed 000) per axis. Writes gp_kernel.json and gp_kernel.png, "
        "and scenario_calibrated.toml: by default with the empirical covariance of the orbit's own calibration "
        "arcs (kernel = \"empirical\", computed and cached now), calibrated across the orbit's RAAN; with "
        "--scenario-kernel fitted the fitted kernel, which holds on the orbit and arc it was fitted on only.",
    )
    p.add_argument("scenario", metavar="SCENARIO", help="scenario TOML file or built-in name")
    p.add_argument("--degree", type=int, default=None, help="degree of the inference model's gravity "
                   "(default: the scenario's inference.dynamics.gravity_degree, 30)")
    p.add_argument("--reference-degree", type=int, default=70, help="degree of the reference field (default 70)")
    p.add_argument("--hours", type=float, default=None,
                   help="length of the calibration arc, h (default: the maneuver duration)")
    p.add_argument("--step", type=float, default=5.0, help="sampling interval of the error, s (default 5)")
    p.add_argument("--max-lag", type=float, default=60.0, help="largest lag used in the kernel fit, s (default 60)")
    p.add_argument("--error", choices=("gravity", "full"), default="gravity",
                   help="what to calibrate on: 'gravity' (seed 000: the truncation error only) or 'full' (the "
                   "whole model error: truncation, Sun, Moon, SRP and drag varying around the orbit, with "
                   "low-frequency band terms)")
    p.add_argument("--scenario-kernel", choices=("empirical", "fitted"), default="empirical",
                   help="the modelling error of scenario_calibrated.toml: 'empirical' (default: kernel = "
                   "\"empirical\", the covariance of this orbit's calibration arcs at four RAAN, calibrated now "
                   "and cached as that key does) or 'fitted' (the kernel fitted here; it holds on this orbit and arc "
                   "only, as the file's comments and gp_kernel.json say)")
    p.add_argument("--kernel", default="deq,deq,deq", help="--error full: short kernel per axis, three of eq/deq "
                   "as radial,along-track,cross-track (default deq,deq,deq: the bands alone carry the power below "
                   "the top band), or 'auto' "
                   "(deq where an EQ kernel overstates the lowest band twofold)")
    p.add_argument("--bands", default="0,1,2,3", help="--error full: band centres in cycles per revolution "
                   "(default 0,1,2,3)")
    p.add_argument("--arcs", type=int, default=1, help="--error full: average the band powers over this many arcs "
                   "of the orbit at RAAN spaced around 360 deg (other Sun geometry and ground track; default 1)")
    p.add_argument("--slow-drag-hours", type=float, default=None, help="--error full: add an along-track 0 cpr "
                   "band of this envelope length (h) for the drag's slow drift (default none)")
    p.add_argument("--band-centres", choices=("integer", "centroid"), default="integer", help="--error full: "
                   "centre each band term on its integer cycles per revolution (default) or on the power centroid "
                   "of its band, per axis (needs --band-shapes line)")
    p.add_argument("--band-shapes", choices=("fitted", "line"), default="fitted", help="--error full: split each "
                   "band's power between a narrow line, a one-period line and a flat floor fitted to the "
                   "periodogram (default), or one one-period line per band")
    p.add_argument("--mean-bins", choices=("skip", "model"), default="skip", help="--error full, fitted shapes: "
                   "leave the two lowest along-track periodogram bins (spread by the removed arc mean) out of the "
                   "fit (default), or fit them with the demeaned process's expected periodogram")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.set_defaults(handler=_handler("run_calibrate"))


def _measurement_options(p) -> None:
    """Frame, time system and SP3 satellite of the measurement file (when it does not say)."""
    p.add_argument("--frame", default=None, help="frame of the positions when the file does not declare it: GCRF, "
                   "EME2000, TEME, TOD, MOD or ITRF (ECEF); a file declaring another one is an error")
    p.add_argument("--time-system", default=None, help="time system of an 'epoch' column when the file does not "
                   "declare it: UTC, GPS, TAI, TT (or UT1, TDB, TCG, TCB, GST, BDT)")
    p.add_argument("--satellite", default=None, metavar="ID", help="SP3 files: the satellite id (e.g. L51); "
                   "needed when the file holds several")


def add_infer(sub) -> None:
    p = sub.add_parser(
        "infer",
        help="infer thrust, drag and the initial state from position measurements (ensemble Kalman update)",
        description="Seed 000 Algorithm 1: sample the Section 6 prior, propagate every member with the "
        "low-fidelity dynamics (truncated gravity, constant drag, thrust, Gaussian-process modelling error), "
        "update with the ensemble Kalman gain. Writes posterior.json, posterior_ensemble.csv, "
        "fitted_trajectory.oem (the fitted states with their covariance), posterior_marginals.png, "
        "thrust_drag_scatter.png and fit_residuals.png.",
    )
    p.add_argument("scenario", metavar="SCENARIO", help="scenario TOML file or built-in name")
    p.add_argument("measurements", metavar="MEASUREMENTS", help="measurement CSV (time_s or epoch, x_m, y_m, z_m, "
                   "optional sigma_x_m, sigma_y_m, sigma_z_m), CCSDS OEM or SP3-c/d")
    _measurement_options(p)
    p.add_argument("--outlier-sigma", type=float, default=None, metavar="S", help="flag fixes whose residual "
                   "exceeds S sigma in the metric of noise plus modelling error (default: inference.outlier_sigma, 5)")
    p.add_argument("--reject-outliers", action="store_true", help="remove the flagged fixes and refit (default: "
                   "inference.outliers, 'flag')")
    p.add_argument("--ensemble", type=int, default=None, metavar="N",
                   help="ensemble size of --method ensemble / es-mda / ies (default: the scenario's "
                   "inference.ensemble_size, 2500); an error with linearized or batch")
    p.add_argument("--force", action="store_true", help=_FORCE)
    p.add_argument("--seed", type=int, default=None, help="random seed (default: the scenario's inference.seed)")
    p.add_argument("--method", type=method, choices=INFERENCE_METHODS, default=None,
                   help="default: linearized when the scenario's modelling error is the empirical covariance "
                   "(kernel = 'empirical', the default of new scenarios), else ensemble; "
                   "ensemble: the single ensemble Kalman update of seed 000; es-mda: "
                   "iterated updates with inflated noise (ES-MDA), more robust to nonlinearity; ies: the "
                   "iterative ensemble smoother, Gauss-Newton steps of every member until they fall below 0.1 "
                   "sigma; linearized: "
                   "Gauss-Newton with the modelling error in the noise; batch: classical least squares without it "
                   f"(over-confident); aliases {_ALIASES}")
    p.add_argument("--iterations", type=int, default=4, help="ES-MDA updates, or the ies iteration limit (default 4)")
    p.add_argument("--degree", type=int, default=None, help="gravity degree of the forward model "
                   "(default: inference.dynamics.gravity_degree)")
    p.add_argument("--step", type=float, default=None, metavar="S", help="integration step, s (default: inference.step_s)")
    p.add_argument("--chunk", type=int, default=None, metavar="N", help="members per propagation batch "
                   "(default: inference.chunk_size)")
    p.add_argument("--truth", metavar="TRUTH.json", default=None, help="truth.json of 'thrust-oed simulate', "
                   "to mark the true values in the figures (without it no truth is drawn)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.set_defaults(handler=_handler("run_infer"))


def add_verify(sub) -> None:
    p = sub.add_parser(
        "verify",
        help="check the designer's predicted sigmas against full inference on brahe data (seed 001 Tables 1-3)",
        description="Simulate brahe truth data at the uniform and the optimised schedules, run the ensemble "
        "Kalman update on each with the information the analytic model assumes (Gaussian prior of seed 001 "
        "Eq. 8, radial/along-track deviations, no modelling error) and print analytical beside numerical sigmas. "
        "Writes verify.json and pseudoinverse_check.png.",
    )
    p.add_argument("scenario", metavar="SCENARIO", help="scenario TOML file or built-in name")
    p.add_argument("--model", choices=DESIGN_MODELS, default="cw", help="cw: the analytic designer's check above "
                   "(default); full: the full-dynamics designer's predicted sigma (with the scenario's GP modelling "
                   "error) against the linearised and ensemble inference over --draws brahe truth/noise draws of the "
                   "uniform and the optimised schedule; writes verify_full.json, draws.csv, verify_full.png; "
                   "resumable; exit status 1 when a ratio leaves 1 +/- 0.1 or a fit failed")
    p.add_argument("--schedule", metavar="RESULT_JSON", help="result.json of `thrust-oed schedule` (with --model "
                   "full: of `schedule --model full`) (default: optimise now)")
    p.add_argument("--ensemble", type=int, default=None, help="ensemble size (default 5000: at 2500 the Monte "
                   "Carlo error of a reduction is ~2 percentage points; --model full: 1000)")
    p.add_argument("--force", action="store_true", help=_FORCE)
    p.add_argument("--seed", type=int, default=0, help="seed of the ensemble (--model full: of the first draw)")
    p.add_argument("--draws", type=int, default=None, help="--model full: truth/noise draws per schedule (default 20)")
    p.add_argument("--ensemble-draws", type=int, default=None,
                   help="--model full: draws that also run the ensemble inference (default 3)")
    p.add_argument("--executor", default=None, help="--model full: serial (default), local, dask or "
                   "dask=SCHEDULER_ADDRESS (checked to answer before any work)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.set_defaults(handler=_handler("run_verify"))


def add_demo(sub) -> None:
    p = sub.add_parser(
        "demo",
        help="the whole story on a built-in scenario: optimise, simulate, infer, compare",
        description="Optimise the schedule, simulate brahe truth data for the uniform and the optimised "
        "schedules, infer the thrust on both and print predicted vs inferred; writes figures and report.md.",
    )
    p.add_argument("scenario", nargs="?", default="single-segment", metavar="SCENARIO",
                   help="scenario TOML file or built-in name (default single-segment)")
    p.add_argument("--ensemble", type=int, default=1000, help="ensemble size (default 1000)")
    p.add_argument("--force", action="store_true", help=_FORCE)
    p.add_argument("--seed", type=int, default=0, help="seed of the ensemble")
    p.add_argument("--out", default="out/demo", metavar="DIR", help="output folder (default out/demo)")
    p.set_defaults(handler=_handler("run_demo"))


def add_diagnose(sub) -> None:
    p = sub.add_parser(
        "diagnose",
        help="find the missing effect: fit the base model, screen candidate effects, confirm and add them",
        description="Gauss-Newton fit of the seed 000 low-fidelity model in the metric of measurement noise plus "
        "GP modelling error; the gap (chi^2/dof, whiteness, radial / along-track / cross-track residuals and periodogram); score-test screening "
        "of the registered candidate effects (inference.dynamics.effects) with Holm correction; confirmation by "
        "likelihood ratio, plausibility, correlation and cross-validation; loop until the gap closes. Prints and "
        "writes the minimum detectable strength of every candidate. Writes diagnosis.json, report.md, residuals.png, "
        "periodogram.png and gap.png. With --plan (no MEASUREMENTS): the detectability table of the planned "
        "measurements alone (plan.json, plan.md with --out). Exit status: 0 gap closed, 1 final fit FAILED, 3 gap NOT closed "
        "(chi2/dof above its bound or residuals not white: the model still misses something), 2 bad input.",
    )
    p.add_argument("scenario", metavar="SCENARIO", help="scenario TOML file or built-in name")
    p.add_argument("measurements", metavar="MEASUREMENTS", nargs="?",
                   help="measurement file (CSV, CCSDS OEM or SP3); not with --plan")
    _measurement_options(p)
    p.add_argument("--out", metavar="DIR", help="output folder (required with MEASUREMENTS)")
    p.add_argument("--plan", action="store_true", help="no data: what the scenario's measurement times (or "
                   "--schedule's) could detect")
    p.add_argument("--schedule", metavar="RESULT_JSON", help="--plan: result.json of `thrust-oed schedule` "
                   "(its measurement times, segments and thrust angles)")
    p.add_argument("--alpha", type=float, default=0.05, help="family-wise significance level = false-alarm "
                   "probability of the minimum detectable strengths (default 0.05)")
    p.add_argument("--max-steps", type=int, default=4, help="most effects added (default 4)")
    p.add_argument("--keep-significant", action="store_true", help="keep every confirmed effect in the final "
                   "model, also one that neither closes a gap nor moves the thrust beyond its sigma")
    p.add_argument("--exclude", metavar="EFFECT[,EFFECT]", action="append", default=[],
                   help="candidate effects your mission rules out (repeatable or comma-separated), e.g. "
                   "mass_depletion when the propellant flow is known: an alias it would be ambiguous with is then "
                   "named alone, and its thrust is not widened to cover it")
    p.add_argument("--degree", type=int, default=None, help="model gravity degree (default: the scenario's)")
    p.add_argument("--step", type=float, default=None, help="maximum integration step, s (default 60)")
    p.add_argument("--truth-thrust", action="store_true",
                   help="report bias/sigma against the scenario's maneuver.true_acceleration_um_s2")
    p.set_defaults(handler=_handler("run_diagnose", "diagnose_handler"))


def add_montecarlo(sub) -> None:
    p = sub.add_parser(
        "montecarlo",
        help="calibration of the thrust error bar by Monte Carlo (seed 000, Section 7.1)",
        description="Draw maneuver lengths U(2, 16) h (thrust on for the first half) and thrusts U(0, 40) um/s^2 "
        "(and the RAAN with --variant raan), simulate brahe data, infer, and compare the normalised errors with a "
        "standard normal. Resumable: finished samples are kept in OUT/campaign/samples.",
    )
    p.add_argument("scenario", nargs="?", default="seed000-example", metavar="SCENARIO",
                   help="base scenario (default seed000-example)")
    p.add_argument("--variant", choices=("fixed", "raan"), default="fixed")
    p.add_argument("--samples", type=int, default=500)
    p.add_argument("--ensemble", type=int, default=None, help="ensemble size of the ensemble methods (default "
                   "inference.ensemble_size); an error with linearized or batch")
    p.add_argument("--force", action="store_true", help=_FORCE)
    p.add_argument("--method", type=method, default=None, choices=INFERENCE_METHODS,
                   help="inference method (default: linearized with the empirical modelling-error covariance, "
                   f"else ensemble; as infer); aliases {_ALIASES}")
    p.add_argument("--seed", type=int, default=0, help="seed of the sample draws")
    p.add_argument("--executor", default="local", help="local, serial, dask or dask=SCHEDULER_ADDRESS (a scheduler "
                   "is checked to answer before any work)")
    p.add_argument("--workers", type=int, default=None, help="local processes or LocalCluster workers")
    p.add_argument("--schedule", metavar="RESULT_JSON", default=None,
                   help="result.json of `thrust-oed schedule` for SCENARIO: every sample keeps the scenario's "
                   "duration and thrust and the schedule's times, segments and thrust angles (only the RAAN, "
                   "with --variant raan, and the noise seed are drawn)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (re-use it to resume)")
    p.set_defaults(handler=_handler("run_montecarlo"))


def _downlink_arguments(p, data_help: str) -> None:
    """SCENARIO, DATA, the measurement-file options and --target of ``update`` and ``replan``."""
    p.add_argument("scenario", metavar="SCENARIO", help="scenario TOML file or built-in name (the campaign)")
    p.add_argument("measurements", metavar="DATA", help=data_help)
    _measurement_options(p)
    p.add_argument("--target", type=float, default=None, metavar="S", help="target 1-sigma of every thrust, "
                   "um/s^2 (default: design.target_sigma_um_s2)")


def add_update(sub) -> None:
    p = sub.add_parser(
        "update",
        help="in flight: the posterior of the fixes downlinked so far and what the rest of the plan will give",
        description="Fit the fixes downlinked so far (the linearised fit with the chained modelling-error "
        "covariance; after the first downlink a sequential update that costs about the new data), predict the "
        "posterior at the end of the campaign if the plan is flown, each thrust's sigma against time, and say "
        "whether the target sigma is met (stop), when it will be, or that it cannot be in this campaign. Run it "
        "after every downlink with the same --out: the folder keeps the state (inflight_state.npz). Writes "
        "posterior.json, posterior_ensemble.csv, update.json and sigma_vs_time.png.",
    )
    _downlink_arguments(p, "the downlink: measurement CSV, CCSDS OEM or SP3 (only the new fixes, or every fix "
                        "so far: the fixes already used are recognised and skipped)")
    p.add_argument("--restart", action="store_true", help="ignore the state in --out and start from this "
                   "downlink alone")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder, the same for every downlink")
    p.set_defaults(handler=_handler("run_update", "inflight_handler"))


def add_replan(sub) -> None:
    p = sub.add_parser(
        "replan",
        help="in flight: re-plan the rest of a campaign from the posterior of the fixes so far",
        description="Update with DATA as 'thrust-oed update' does (or start from the state in --out when DATA "
        "brings nothing new), then predict the end-of-campaign posterior of candidate plans for the rest: as "
        "planned, the downlink budget's fixes spread uniformly, the fixes on the firings, the firings not yet "
        "begun lengthened within the scenario's constraints, and stopping now. Says which one reaches the "
        "target sigma earliest (or gives the smallest thrust sigmas), its gain over the plan, or that the plan "
        "is best. Writes replan.json (every candidate, the best one's fix times and firings) besides the "
        "update's files.",
    )
    _downlink_arguments(p, "the downlink (as for update)")
    p.add_argument("--budget", type=int, default=None, metavar="N", help="fixes the downlinks can still bring "
                   "(default: the plan's remaining fixes)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder, the same as update's")
    p.set_defaults(handler=_handler("run_replan", "inflight_handler"))


def register(sub) -> None:
    """Add this package's sub-commands to the ``thrust-oed`` parser."""
    add_simulate(sub)
    add_calibrate(sub)
    add_infer(sub)
    add_update(sub)
    add_replan(sub)
    add_verify(sub)
    add_demo(sub)
    add_montecarlo(sub)
    add_diagnose(sub)
