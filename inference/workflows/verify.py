"""``thrust-oed verify``: check the designer's predicted posterior against full inference
on brahe truth data (seed 001, Tables 1-3 "Numerical Inference" columns; Figs. 1 and 3).

For the uniform and the optimised schedule, brahe simulates the measured positions and an
ensemble Kalman update (seed 000, Algorithm 1) over the full CasADi dynamics infers the
parameters.  To compare like with like, the inference uses the information the analytic
prediction (seed 001, Eq. 6) assumes:

* a Gaussian prior of seed 001 Eq. 8 on the initial radial/along-track position and
  velocity deviations (the same sigmas on the cross-track ones, which decouple) in the
  rotating local frame about the true initial state, and on drag and each thrust about
  their true values;
* measurement noise Sigma_y = sigma^2 I on every axis;
* no Gaussian-process modelling error (the linear model has none).

What still differs, and is what the check measures: the linear model's Clohessy-Wiltshire
and Eq. 4-5 sensitivities against the nonlinear J2..J30 dynamics, the inertial 3-axis
measurements against radial/along-track deviations (the cross-track axis only informs the
cross-track state), the truth's varying drag against a constant one, and the ensemble's
Monte Carlo error (~1/sqrt(2N) relative on a sigma).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from inference.estimation.settings import check_ensemble_size
from inference.estimation.verdicts import posterior_verdict
from inference.workflows.figures import pyplot, save_figure
from oed.design.problem import design_problem
from oed.frames import rsw_basis
from oed.measurements import check_times
from oed.results import output_dir, plain, write_json
from oed.scenario import Scenario, load_scenario

__all__ = ["verification_prior", "VerificationEnsemble", "propagate_verification", "numerical_posterior",
           "numerical_measurement_matrix", "optimized_schedule", "check_verify_ensemble", "start_uniform_truth", "verify",
           "format_verify"]


def verification_prior(scenario: Scenario, x0_true, accelerations_um_s2, drag_um_s2, n: int, rng):
    """Seed 001 Eq. 8 prior as an ensemble in the inference parameters.

    Returns ``(Psi (n, 7+k), local (n, 6+1+k))`` where ``local`` holds the deviations
    ``[dr0, ds0, dw0, dvr0, dvs0, dvw0, drag, a1..ak]`` in the rotating local frame (the
    velocity deviations are rates seen in the frame rotating with the orbit, as in CW).
    """
    pr = scenario.prior
    sp, sv, sa = pr.position_sigma_m, pr.velocity_sigma_m_s, pr.acceleration_sigma_um_s2
    sd = pr.drag_sigma_um_s2 if pr.drag_sigma_um_s2 is not None else sa
    if None in (sp, sv, sa, sd):
        raise ValueError("prior: verify needs a Gaussian prior on position, velocity and accelerations "
                         "(prior.position_sigma_m, velocity_sigma_m_s, acceleration_sigma_um_s2)")
    k = scenario.maneuver.n_segments
    r0, v0 = np.asarray(x0_true[:3]), np.asarray(x0_true[3:6])
    M = rsw_basis(r0, v0)                               # rows R, S, W
    omega = np.cross(r0, v0) / np.dot(r0, r0)      # orbit-frame rotation rate
    dpos = rng.standard_normal((n, 3)) * sp
    dvel = rng.standard_normal((n, 3)) * sv
    drag = drag_um_s2 + rng.standard_normal(n) * sd
    acc = np.asarray(accelerations_um_s2)[None, :] + rng.standard_normal((n, k)) * sa
    dr_i = dpos @ M                                # local -> inertial
    dv_i = dvel @ M + np.cross(omega, dr_i)        # rotating-frame rate -> inertial velocity
    Psi = np.hstack([r0 + dr_i, v0 + dv_i, drag[:, None], acc])
    local = np.hstack([dpos, dvel, drag[:, None], acc])
    return Psi, local


def numerical_measurement_matrix(reference, local, positions):
    """The linear model estimated from the prior ensemble (seed 001, Figs. 1 and 3): the
    radial/along-track deviations of each member from the reference trajectory (``reference``,
    ``(m, 6)`` states of the prior mean at the fixes) regressed on its local-frame parameter
    deviations.  Returns ``H_num`` (2m, 4+1+k) in seed 001's parameter order
    ``[dr0, ds0, dvr0, dvs0, drag, a1..ak]``."""
    ref = np.asarray(reference)
    M = rsw_basis(ref[:, :3], ref[:, 3:])               # (m, 3, 3)
    d = positions - ref[None, :, :3]               # (N, m, 3)
    loc = np.einsum("mij,nmj->nmi", M, d)          # (N, m, [R, S, W])
    Y = np.concatenate([loc[:, :, 0], loc[:, :, 1]], axis=1)   # (N, 2m)
    X = local - local.mean(axis=0)
    Yc = Y - Y.mean(axis=0)
    coef, *_ = np.linalg.lstsq(X, Yc, rcond=None)  # (q, 2m)
    H = coef.T                                     # columns: dr, ds, dw, dvr, dvs, dvw, drag, a...
    keep = [0, 1, 3, 4] + list(range(6, H.shape[1]))
    return H[:, keep]


@dataclasses.dataclass
class VerificationEnsemble:
    """The verification prior's ensemble propagated once (:func:`propagate_verification`), at
    the union of the schedules' fixes when their firings are the same."""

    times_s: np.ndarray
    names: list
    Psi: np.ndarray
    local: np.ndarray
    positions: np.ndarray          # (N, m, 3) at times_s
    reference: np.ndarray          # (m, 6) states of the prior mean at times_s
    rng_state: dict                # the prior's stream after the draws: each update's perturbations go on from it
    propagation_s: float

    def at(self, times_s):
        """``(positions, reference)`` at the fixes ``times_s`` (each one of :attr:`times_s`)."""
        t = np.asarray(times_s, dtype=float)
        rows = np.searchsorted(self.times_s, t)
        if np.any(rows >= self.times_s.size) or not np.array_equal(self.times_s[np.minimum(rows, self.times_s.size - 1)], t):
            raise ValueError("times_s: expected fixes of the propagated ensemble")
        return self.positions[:, rows], self.reference[rows]


def propagate_verification(scenario: Scenario, times_s, x0_true, accelerations_um_s2, drag_um_s2,
                           ensemble_size: int = 2500, seed: int = 0, degree: int | None = None,
                           step_s: float | None = None, compiled: bool = True) -> VerificationEnsemble:
    """The prior ensemble of :func:`verification_prior` (stream ``seed``) propagated through the
    full dynamics to ``times_s`` (sorted), without modelling error: deterministic, so one
    propagation serves every schedule of the same firings."""
    from inference.dynamics.propagator import ForwardModel

    t = np.unique(np.asarray(times_s, dtype=float))
    rng = np.random.default_rng(seed)
    fm = ForwardModel(scenario, t, degree=degree, step_s=step_s, compiled=compiled)
    Psi, local = verification_prior(scenario, x0_true, accelerations_um_s2, drag_um_s2, ensemble_size, rng)
    t0 = time.perf_counter()
    pos = fm.propagate(Psi)
    prop = time.perf_counter() - t0
    ref = fm.trajectory(Psi.mean(axis=0))[fm.grid.measurement_index]
    return VerificationEnsemble(t, list(fm.parameter_names), Psi, local, pos, ref, rng.bit_generator.state, prop)


def numerical_posterior(scenario: Scenario, times_s, measured_positions, x0_true, accelerations_um_s2,
                        drag_um_s2, ensemble_size: int = 2500, seed: int = 0, degree: int | None = None,
                        step_s: float | None = None, compiled: bool = True, progress: bool = False,
                        ensemble: VerificationEnsemble | None = None) -> dict:
    """Ensemble Kalman update with the verification prior (see module doc); ``ensemble``: the
    prior already propagated to these fixes (and others), else propagated here."""
    from inference.estimation import enkf as enku

    if ensemble is None:
        ensemble = propagate_verification(scenario, times_s, x0_true, accelerations_um_s2, drag_um_s2,
                                          ensemble_size, seed, degree, step_s, compiled)
    pos, ref = ensemble.at(times_s)
    rng = np.random.default_rng()
    rng.bit_generator.state = ensemble.rng_state
    sigma = scenario.measurements.sigma_m
    # seed 001 Eq. 2: radial and along-track deviations from the reference trajectory
    # (the prior mean), in the reference's local frame; the noise stays sigma^2 I
    M = rsw_basis(ref[:, :3], ref[:, 3:])

    def vec(p):
        loc = np.einsum("mij,...mj->...mi", M, np.asarray(p) - ref[:, :3])
        return np.concatenate([loc[..., 0], loc[..., 1]], axis=-1)

    pred = vec(pos)
    Lam = enku.perturb(pred, sigma, rng)
    y = vec(measured_positions)
    post = enku.enkf_update(ensemble.Psi, Lam, y, noise_sigma_m=sigma, predicted=pred, method="svd")
    H_num = numerical_measurement_matrix(ref, ensemble.local, pos)
    nis = enku.nis(Lam, y) if Lam.shape[0] > Lam.shape[1] + 2 else None
    return {
        "names": ensemble.names,
        "mean": post.mean(axis=0),
        "sigma": post.std(axis=0, ddof=1),
        "H_numerical": H_num,
        "propagation_s": ensemble.propagation_s,
        "verdict": posterior_verdict("ensemble", nis=nis),
    }


def check_verify_ensemble(scenario: Scenario, ensemble_size: int, force: bool = False) -> str | None:
    """The ensemble-size floor of the verification ensemble: 2 measurement components per
    fix (radial, along-track) and ``7 + k`` parameters (:func:`inference.estimation.settings.check_ensemble_size`)."""
    return check_ensemble_size(ensemble_size, 2 * scenario.measurement_count, 7 + scenario.maneuver.n_segments,
                               force=force, option="--ensemble")


def start_uniform_truth(scenario: Scenario):
    """The brahe truth of the uniform schedule (``scenario.uniform_times_s()``, noise seed
    ``truth.seed``) started in the background (:mod:`inference.truth.background`), for
    :func:`verify`'s ``truths``, so that it is simulated while the schedule is optimised."""
    from inference.truth.background import simulate_in_background

    return simulate_in_background(scenario, times_s=scenario.uniform_times_s(), seed=scenario.truth.seed)


def optimized_schedule(scenario: Scenario, schedule_result: dict) -> tuple[np.ndarray, np.ndarray]:
    """The measurement times (s) and segments (s, (n, 2)) of a ``thrust-oed schedule``
    result, checked against the scenario (times inside the maneuver, one segment per
    thrust segment)."""
    if "measurement_times_s" not in schedule_result:
        raise ValueError("schedule: expected a result.json of `thrust-oed schedule` with 'measurement_times_s'")
    tau = check_times(schedule_result["measurement_times_s"], "schedule measurement_times_s", min_count=2,
                      duration_s=scenario.maneuver.duration_s)
    seg = np.asarray(schedule_result.get("segments_h", scenario.maneuver.segments_h), dtype=float) * 3600.0
    if seg.shape != scenario.maneuver.segments_s.shape:
        raise ValueError(f"schedule segments_h: expected {scenario.maneuver.n_segments} segment(s) of "
                         f"scenario '{scenario.name}', got an array of shape {seg.shape}")
    return tau, seg


def verify(scenario, schedule_result: dict | None = None, out=None, ensemble_size: int = 5000, seed: int = 0,
           degree: int | None = None, step_s: float | None = None, compiled: bool = True,
           progress: bool = True, force: bool = False, truths: dict | None = None) -> dict:
    """Analytic (Eq. 6 of seed 001) against numerical (ensemble) sigmas for the uniform and
    the optimised schedule; writes ``verify.json`` and ``pseudoinverse_check.png``.

    Args:
        scenario: scenario or built-in name.
        schedule_result: a ``thrust-oed schedule`` result (default: optimise now).
        out: output folder, or ``None`` to write nothing.
        ensemble_size: members of each ensemble update (>= 2).
        seed: seed of the ensembles (the truth noise uses ``truth.seed``).
        degree, step_s: forward-model gravity degree and integration step, s.
        force: run an ensemble below its size floor (2 components per fix here:
            :func:`inference.estimation.settings.check_ensemble_size`).
        truths: the uniform schedule's truth already under way (``{"uniform": future}`` of
            :func:`start_uniform_truth`);
            the others are started here, in the background while the one before is inferred.

    Returns:
        dict with per drag/thrust parameter the analytic and numerical sigmas (um/s^2) of
        both schedules and their changes in percent, and per schedule the ``verdict``
        (the NIS of the verification ensemble, :mod:`inference.estimation.verdicts`).
    """
    from inference.truth.background import simulate_in_background
    from oed.design.information import measurement_pseudoinverse
    from oed.design.schedule import schedule

    t_start = time.perf_counter()
    if not (isinstance(ensemble_size, (int, np.integer)) and ensemble_size >= 2):
        raise ValueError(f"ensemble_size: expected an integer >= 2, got {plain(ensemble_size)}")
    sc = load_scenario(scenario)
    check_verify_ensemble(sc, ensemble_size, force)
    if compiled:  # the forward model's library builds in the background while the truth is simulated
        from inference.dynamics.propagator import start_forward_compile

        start_forward_compile(sc.inference.gravity_degree if degree is None else degree)
    pending = dict(truths or {})
    if "uniform" not in pending:  # simulated while the schedule is optimised
        pending["uniform"] = start_uniform_truth(sc)
    if schedule_result is None:
        schedule_result = schedule(sc, out=None, figures=False)
    tau_opt, seg_opt = optimized_schedule(sc, schedule_result)
    problem = design_problem(sc)
    tau = {"uniform": problem.tau_nominal_s, "optimized": tau_opt}
    segs = {"uniform": problem.segments_s, "optimized": seg_opt}
    if not np.allclose(seg_opt, problem.segments_s):
        sc_opt = sc.replace(maneuver=dataclasses.replace(sc.maneuver, segments_h=tuple(map(tuple, seg_opt / 3600.0))))
    else:
        sc_opt = sc
    scen = {"uniform": sc, "optimized": sc_opt}
    analytic, numerical, H_an, H_nu = {}, {}, {}, {}
    if "optimized" not in pending:  # simulated while the uniform schedule's ensemble runs
        pending["optimized"] = simulate_in_background(sc_opt, times_s=tau_opt, seed=sc.truth.seed + 1)
    truths, shared = {}, None
    for kind in ("uniform", "optimized"):
        truth = pending[kind].result()
        truths[kind] = truth
        drag_true = float(truth.mean_along_track_drag_um_s2)
        if sc_opt is sc and shared is None:
            # the same firings: the prior about the uniform truth (the optimised one is the same
            # trajectory to its integration error) propagated once to both schedules' fixes
            shared = propagate_verification(sc, np.concatenate([tau["uniform"], tau["optimized"]]),
                                            truth.initial_state, truth.accelerations_um_s2, drag_true,
                                            ensemble_size, seed, degree, step_s, compiled)
        num = numerical_posterior(scen[kind], tau[kind], truth.measured_positions_m, truth.initial_state,
                                  truth.accelerations_um_s2, drag_true, ensemble_size=ensemble_size, seed=seed,
                                  degree=degree, step_s=step_s, compiled=compiled, progress=progress, ensemble=shared)
        numerical[kind] = num
        analytic[kind] = problem.sigma(tau[kind], segs[kind])
        H_an[kind] = measurement_pseudoinverse(problem.H(tau[kind], segs[kind]))
        H_nu[kind] = measurement_pseudoinverse(num["H_numerical"])
    rows = {}
    inf_names = numerical["uniform"]["names"]
    for p in [problem.names[i] for i in problem.acceleration_index]:
        j = inf_names.index(p)
        r = {
            "sigma_analytic_uniform": analytic["uniform"][p],
            "sigma_numerical_uniform": float(numerical["uniform"]["sigma"][j]),
            "sigma_analytic_optimized": analytic["optimized"][p],
            "sigma_numerical_optimized": float(numerical["optimized"]["sigma"][j]),
        }
        r["change_analytic_percent"] = 100 * (r["sigma_analytic_optimized"] / r["sigma_analytic_uniform"] - 1)
        r["change_numerical_percent"] = 100 * (r["sigma_numerical_optimized"] / r["sigma_numerical_uniform"] - 1)
        r["agreement_uniform_percent"] = 100 * (r["sigma_numerical_uniform"] / r["sigma_analytic_uniform"] - 1)
        r["agreement_optimized_percent"] = 100 * (r["sigma_numerical_optimized"] / r["sigma_analytic_optimized"] - 1)
        r["mean_numerical_uniform"] = float(numerical["uniform"]["mean"][j])
        r["mean_numerical_optimized"] = float(numerical["optimized"]["mean"][j])
        # the along-track pseudoinverse row, analytic against numerical (the figure's curves)
        i, m = problem.names.index(p), tau["uniform"].size
        r["pseudoinverse_correlation_uniform"] = float(np.corrcoef(H_an["uniform"][i, m:], H_nu["uniform"][i, m:])[0, 1])
        rows[p] = r
    result = {
        "scenario": sc.name,
        "criterion": schedule_result["criterion"],
        "ensemble_size": ensemble_size,
        "seed": seed,
        "rows": rows,
        "true_drag_um_s2": {k: float(t.mean_along_track_drag_um_s2) for k, t in truths.items()},
        "true_acceleration_um_s2": list(map(float, truths["uniform"].accelerations_um_s2)),
        "inference": "ensemble Kalman update, Gaussian prior of seed 001 Eq. 8, no GP modelling error",
        "prior": "[prior] (seed 001 Eq. 8, the designer's) about the true values",
        "verdict": {k: numerical[k]["verdict"] for k in ("uniform", "optimized")},
        "wall_time_s": time.perf_counter() - t_start,
    }
    if out is not None:
        d = output_dir(out)
        write_json(d / "verify.json", result)
        _plot(d / "pseudoinverse_check.png", problem, tau, segs, H_an, H_nu, sc.name)
        result["figures"] = ["pseudoinverse_check.png"]
    return result


def _plot(path: Path, problem, tau, segs, H_an, H_nu, title):
    plt = pyplot()
    rows = problem.acceleration_index
    fig, axes = plt.subplots(2, 1, figsize=(8, 6.4), sharex=True)
    for ax, kind in zip(axes, ("uniform", "optimized")):
        m = tau[kind].size
        for c, i in enumerate(rows):
            ax.plot(tau[kind] / 3600, H_an[kind][i, m:] * 1e3, "-", color=f"C{c}", lw=1.2,
                    label=f"{problem.names[i]} analytical")
            ax.plot(tau[kind] / 3600, H_nu[kind][i, m:] * 1e3, "o", color=f"C{c}", ms=3,
                    label=f"{problem.names[i]} numerical")
        for k, (a, b) in enumerate(segs[kind]):
            ax.axvspan(a / 3600, b / 3600, color=f"C{k + 1}", alpha=0.1, lw=0)
        ax.set_ylabel("along-track H\u207a [(um/s\u00b2)/km]")  # Unicode, not mathtext: ~0.2 s less
        ax.set_title(f"{title}: {kind} schedule", fontsize=10)
        ax.legend(fontsize=7, ncol=2)
    axes[-1].set_xlabel("time [h]")
    save_figure(fig, path)


def format_verify(result: dict) -> str:
    lines = [f"{'':6s} {'analytic':>20s} {'numerical':>20s} {'change %':>16s}",
             f"{'':6s} {'uniform':>9s} {'optimized':>10s} {'uniform':>9s} {'optimized':>10s} "
             f"{'analytic':>8s} {'numer.':>7s}"]
    for p, r in result["rows"].items():
        lines.append(f"{p:6s} {r['sigma_analytic_uniform']:9.4f} {r['sigma_analytic_optimized']:10.4f} "
                     f"{r['sigma_numerical_uniform']:9.4f} {r['sigma_numerical_optimized']:10.4f} "
                     f"{r['change_analytic_percent']:8.1f} {r['change_numerical_percent']:7.1f}")
    return "\n".join(lines)
