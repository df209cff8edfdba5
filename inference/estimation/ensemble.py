"""The ensemble Kalman inference of seed 000 (Algorithm 1): prior ensemble, process-noise
realisations, ensemble propagation, perturbed observations, one ensemble Kalman update.

    Psi   ~ P(psi)                                    (Algorithm 1, line 5; Section 6)
    n_i   ~ GP(0, eta) per member, RSW axes           (Section 5, Eq. 10, Table 3)
    Lam_i = f(Psi_i; n_i) + nu_i                      (line 6; Eqs. 3, 5, 9)
    Psi+  = Psi - K (Lam - lambda*)                   (lines 7-10; Eqs. 7-8)

The measurement vector is ordered as seed 000 Eq. 3: all x, then all y, then all z.
Members are propagated in chunks of ``chunk_size`` (progress bar, bounded memory: the
process noise of one chunk is ``chunk x K x 3`` doubles).

Random streams: ``numpy.random.SeedSequence(seed).spawn(3)`` gives independent streams
for the prior, the process noise (one stream per member,
:class:`inference.noise.step_noise.StepNoise`) and the measurement perturbations, so one
seed reproduces a run whatever the chunk size.

The prior predictive (:func:`prior_predictive`) and the posterior summary
(:func:`ensemble_posterior`) are shared with ES-MDA (:mod:`inference.estimation.es_mda`).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from inference.estimation import enkf
from inference.estimation.fit import (
    fit_statistics,
    no_fit,
    residual_band_rsw,
    time_blocks,
)
from inference.estimation.observations import Observations
from inference.estimation.outliers import screen_fit
from inference.estimation.posterior import Posterior
from inference.estimation.priors import (
    PriorSpec,
    parameter_names,
    prior_provenance,
    prior_spec,
)
from inference.estimation.settings import EstimationSettings, check_ensemble_size
from inference.estimation.trajectory import central_sensitivities, fitted_trajectory
from inference.estimation.verdicts import posterior_verdict
from inference.noise.step_noise import StepNoise
from oed.measurements import measurement_vector
from oed.scenario import Scenario

__all__ = ["PriorPredictive", "prior_predictive", "propagate_ensemble", "ensemble_posterior", "ensemble_kalman"]


def _progress(total: int, enabled: bool, desc: str):
    if enabled:
        from tqdm.auto import tqdm

        return tqdm(total=total, desc=desc, unit="member", file=sys.stderr, dynamic_ncols=True)

    class _Null:
        def update(self, n):
            pass

        def close(self):
            pass

    return _Null()


def propagate_ensemble(fm, Psi, chunk: int, noise: StepNoise | None, progress: bool, desc: str,
                       stream: int = 0, noise_scale: float = 1.0) -> np.ndarray:
    """Predictions ``f(Psi_i; n_i)`` of seed 000 Eq. 9 in Eq. 3 order, propagated in chunks,
    each member with its own process-noise path of draw ``stream``.

    Args:
        fm: forward model (``propagate(psi, noise) -> (N, m, 3)``, ``measurement_times_s``).
        Psi: ``(N, p)`` parameter rows (m, m/s, um/s^2).
        chunk: members per call of ``fm.propagate``.
        noise: the process noise, or ``None`` for none.
        progress: show a progress bar titled ``desc``.
        desc: the bar's title.
        stream: process-noise draw.
        noise_scale: factor on the process noise (ES-MDA inflation).

    Returns:
        ``(N, 3m)`` predicted measurement vectors, m.
    """
    N = Psi.shape[0]
    m = np.asarray(fm.measurement_times_s).size
    F = np.empty((N, 3 * m))
    bar = _progress(N, progress, desc)
    try:
        for a in range(0, N, chunk):
            b = min(N, a + chunk)
            nz = None if noise is None else noise.members(range(a, b), stream, noise_scale)
            P = np.asarray(fm.propagate(Psi[a:b], nz), dtype=float)
            if P.shape != (b - a, m, 3):
                raise RuntimeError(f"forward model returned shape {P.shape}, expected {(b - a, m, 3)}")
            F[a:b] = measurement_vector(P)
            bar.update(b - a)
    finally:
        bar.close()
    if not np.all(np.isfinite(F)):
        bad = int(np.nonzero(~np.all(np.isfinite(F), axis=1))[0][0])
        raise RuntimeError(f"forward model produced non-finite positions for member {bad}: {Psi[bad]}")
    return F


@dataclass
class PriorPredictive:
    """The first half of Algorithm 1 (lines 5-6) and its consistency diagnostic.

    Attributes:
        forward: the forward model.
        spec: the prior (seed 000 Section 6).
        prior: ``(N, p)`` prior ensemble.
        predicted: ``(N, 3m)`` noise-free-measurement predictions ``f(Psi_i; n_i)``, m.
        whitened: ``(N, 3m)`` ``predicted`` whitened by the measurement noise,
            :meth:`inference.estimation.observations.Observations.whiten`.
        perturbed: ``(N, 3m)`` ``whitened`` plus the whitened measurement noise ``N(0, I)``.
        noise: the process noise (``None`` when ``inference.process_noise`` is off).
        rng_perturb: the measurement-perturbation stream (ES-MDA draws from it again).
        nis: NIS of the prior predictive, ``None`` when unavailable.
        nis_note: why ``nis`` is ``None`` (or ``None``).
        timings_s: wall time of the stages, s.
        forced: the warning of an ensemble run below the floor with ``force``
            (:func:`inference.estimation.settings.check_ensemble_size`), else ``None``.
    """

    forward: object
    spec: PriorSpec
    prior: np.ndarray
    predicted: np.ndarray
    whitened: np.ndarray
    perturbed: np.ndarray
    noise: StepNoise | None
    rng_perturb: np.random.Generator
    nis: enkf.NISResult | None
    nis_note: str | None
    timings_s: dict
    forced: str | None = None


def _forward_model(scenario: Scenario, times_s, settings: EstimationSettings):
    from inference.dynamics.propagator import ForwardModel

    kw = {} if settings.threads is None else {"threads": settings.threads}
    return ForwardModel(scenario, times_s, degree=settings.degree, step_s=settings.step_s,
                        compiled=settings.compiled, **kw)


def prior_predictive(scenario: Scenario, obs: Observations, settings: EstimationSettings,
                     forward=None) -> PriorPredictive:
    """Sample the prior, propagate it with process noise and perturb the predictions
    (seed 000 Algorithm 1, lines 5-6), and the NIS of the result (:func:`enkf.nis`).

    Args:
        scenario: the scenario.
        obs: the checked observations.
        settings: resolved settings (:meth:`EstimationSettings.resolved`).
        forward: a ready forward model for ``obs.times_s`` (default: built from ``settings``).

    Returns:
        :class:`PriorPredictive`.

    Raises:
        ValueError: an ensemble below the floor without ``settings.force``
            (:func:`inference.estimation.settings.check_ensemble_size`).
    """
    s = scenario.inference
    forced = check_ensemble_size(settings.ensemble_size, 3 * obs.count, len(parameter_names(scenario)),
                                 force=settings.force)
    timings = {}
    t0 = time.perf_counter()
    fm = forward if forward is not None else _forward_model(scenario, obs.times_s, settings)
    if not np.allclose(np.asarray(fm.measurement_times_s), obs.times_s):
        raise ValueError("forward: the forward model was built for other measurement times")
    timings["forward_model_s"] = time.perf_counter() - t0

    ss_prior, ss_noise, ss_meas = np.random.SeedSequence(settings.seed).spawn(3)
    rng_prior, rng_meas = np.random.default_rng(ss_prior), np.random.default_rng(ss_meas)
    noise = (StepNoise(fm.noise_times_s(), fm.step_lengths_s, scenario, int(ss_noise.generate_state(1)[0]))
             if s.process_noise else None)
    t0 = time.perf_counter()
    spec = prior_spec(scenario, obs.times_s, obs.positions_m, names=list(fm.parameter_names))
    Psi = spec.sample(settings.ensemble_size, rng_prior)
    timings["prior_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    F = propagate_ensemble(fm, Psi, settings.chunk_size, noise, settings.progress, f"propagating {scenario.name}")
    timings["propagation_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    Fw = obs.whiten(F)
    Lam = enkf.perturb(Fw, 1.0, rng_meas)  # whitened: the measurement noise is N(0, I)
    N, d = Lam.shape
    nis, nis_note = None, None if N > d + 2 else f"NIS needs more than d + 2 = {d + 2} members"
    if N > d + 2:
        try:
            nis = enkf.nis(Lam, obs.whiten(obs.vector_m))  # invariant under the whitening
        except ValueError as exc:  # a diagnostic must not stop the inference: say why it is missing
            nis_note = str(exc)
    timings["nis_s"] = time.perf_counter() - t0
    return PriorPredictive(fm, spec, Psi, F, Fw, Lam, noise, rng_meas, nis, nis_note, timings, forced)


BAND_MEMBERS = 200
"""Process-noise draws propagated at the posterior mean for the predicted residual band."""
BAND_STREAM = 1 << 20
"""The process-noise draw of the band (far from the draws of the ES-MDA updates)."""


def _states_at(fm, obs: Observations):
    """``psi -> (m, 6)`` the noise-free states at the measurement times."""
    def states(psi):
        st = np.asarray(fm.trajectory(np.asarray(psi, dtype=float)), dtype=float)
        return st[np.asarray(fm.grid.measurement_index, dtype=int)] if st.shape[0] != obs.count else st
    return states


def _residual_fit(pp: PriorPredictive, summary: enkf.EnsembleSummary, obs: Observations, settings: EstimationSettings,
                  free_parameters: int) -> tuple[dict, dict]:
    """Fit statistics of the noise-free trajectory of the posterior mean (chi-square in the
    per-fix ``R_meas``), and the predicted band of its residuals ``R S^-1 R`` (= ``R - J P J^T``,
    :func:`inference.estimation.fit.residual_band_rsw`): ``R`` is ``R_meas`` plus the spread
    of :data:`BAND_MEMBERS` process-noise draws propagated at the posterior mean, ``S`` the
    prior-predictive covariance the gain inverts (``C_f + R_meas``)."""
    fm = pp.forward
    st = _states_at(fm, obs)(summary.mean)
    res = obs.positions_m - st[:, :3]
    chi2 = float(np.sum(obs.whiten(measurement_vector(res)) ** 2))
    fit, resid = fit_statistics(obs.times_s, res, st, chi2=chi2, free_parameters=free_parameters, metric=obs.metric)
    R_meas = obs.noise_covariance()
    R = R_meas.copy()
    if pp.noise is not None:  # the modelling error at the estimate
        R += np.atleast_2d(np.cov(propagate_ensemble(fm, np.tile(summary.mean, (BAND_MEMBERS, 1)), settings.chunk_size,
                                                     pp.noise, False, "", stream=BAND_STREAM), rowvar=False))
    S = np.atleast_2d(np.cov(pp.predicted, rowvar=False)) + R_meas
    C = R @ scipy.linalg.cho_solve(scipy.linalg.cho_factor(S, lower=True), R)
    resid["band_rsw_m"] = residual_band_rsw(time_blocks(0.5 * (C + C.T), obs.count), st)
    return fit, resid


def _outliers(pp: PriorPredictive, obs: Observations, psi_mean, residual_m, threshold_sigma: float) -> dict:
    """The outlier screen of an ensemble fit (:mod:`inference.estimation.outliers`): ``J`` and
    the modelling-error covariance from the prior predictive, by regressing the whitened
    predictions on the free parameters (``J = (A^+ B)^T``; the part of the predictions the
    parameters do not explain, ``cov(B - A J^T)``, is the process noise), plus ``I``."""
    free = np.array([k != "fixed" for k in pp.spec.kinds])
    A = pp.prior[:, free] - pp.prior[:, free].mean(axis=0)
    B = pp.whitened - pp.whitened.mean(axis=0)
    G = np.linalg.lstsq(A, B, rcond=None)[0]  # (p, 3m)
    E = B - A @ G
    dof = max(A.shape[0] - 1 - A.shape[1], 1)
    cov = E.T @ E / dof + np.eye(B.shape[1])
    return screen_fit(obs, residual_m, cov, G.T, psi_mean, pp.spec, free, threshold_sigma,
                      "R + modelling error of the prior-predictive ensemble (regressed on the parameters)")


def ensemble_posterior(scenario: Scenario, obs: Observations, settings: EstimationSettings, pp: PriorPredictive,
                       posterior: np.ndarray, method: str, *, history: list | None, t_start: float,
                       converged: bool | None = None, fit_status: str | None = None) -> Posterior:
    """Summarise a posterior ensemble as a :class:`Posterior` (with the fit statistics of
    its mean when ``settings.residuals``).

    Args:
        scenario, obs, settings: as given to the method.
        pp: the method's prior predictive.
        posterior: ``(N, p)`` posterior ensemble.
        method: the method's name.
        history: per-update records (``None`` for a single update).
        t_start: ``time.perf_counter()`` at the start of the method.
        converged, fit_status: whether an iterative method converged and how it ended
            (``None``: not iterative), for the verdict.
    """
    summary = enkf.summarize(posterior)
    timings = pp.timings_s
    free = sum(k != "fixed" for k in pp.spec.kinds)
    fit, resid, outliers, trajectory = no_fit(obs.metric), {}, None, {}
    if settings.residuals:
        t0 = time.perf_counter()
        fit, resid = _residual_fit(pp, summary, obs, settings, free)
        timings["residuals_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        outliers = _outliers(pp, obs, summary.mean, resid["residual_m"], settings.outlier_sigma)
        timings["outliers_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        states_at = _states_at(pp.forward, obs)
        S = central_sensitivities(states_at, summary.mean, summary.sigma)
        trajectory = fitted_trajectory(obs.times_s, states_at(summary.mean), S, summary.covariance)
        timings["trajectory_covariance_s"] = time.perf_counter() - t0
    prior_summary = enkf.summarize(pp.prior)
    prior = {**pp.spec.to_dict(), "treatment": "sampled", "ensemble_mean": prior_summary.mean,
             "ensemble_sigma": prior_summary.sigma, **prior_provenance(scenario, pp.spec)}
    # without process noise the residual chi^2 in R_meas is the method's own noise model
    tested = pp.noise is None and fit["chi2"] is not None
    verdict = posterior_verdict(method, nis=pp.nis, fit_chi2=(fit["chi2"], fit["dof"]) if tested else None,
                                prior=prior, mean=summary.mean, note=pp.nis_note, converged=converged,
                                fit_status=fit_status)
    fm = pp.forward
    return Posterior(
        scenario_name=scenario.name, parameters=list(fm.parameter_names), ensemble=posterior, summary=summary,
        method=method, seed=settings.seed, ensemble_size=int(posterior.shape[0]), measurement_count=obs.count,
        wall_time_s=time.perf_counter() - t_start, nis=pp.nis, prior=prior, timings_s=timings, fit=fit,
        outliers=outliers, history=history, residuals=resid, trajectory=trajectory, verdict=verdict,
        spacecraft=scenario.spacecraft,
        extra={
            "gain": settings.gain,
            **({"iterations": settings.iterations} if method == "es-mda" else {}),
            "chunk_size": settings.chunk_size,
            "gravity_degree": fm.degree,
            "step_s": fm.step_max_s,
            "process_noise": pp.noise is not None,
            "noise_sigma_m": obs.sigma_m,
            "measurement_source": obs.source,
            **({"nis_unavailable": pp.nis_note} if pp.nis_note else {}),
            **({"forced": pp.forced} if pp.forced else {}),
        },
    )


def ensemble_kalman(scenario: Scenario, obs: Observations, settings: EstimationSettings,
                    model=None) -> Posterior:
    """The single ensemble Kalman update of seed 000 (Algorithm 1, Eqs. 7-8).

    Args:
        scenario: the scenario.
        obs: checked observations (:func:`inference.estimation.observations.observations`).
        settings: resolved settings (:meth:`EstimationSettings.resolved`).
        model: a ready :class:`inference.dynamics.propagator.ForwardModel` for ``obs.times_s``
            (default: built from ``settings``).

    Returns:
        :class:`Posterior` of method ``"ensemble"`` (``history`` ``None``).
    """
    t_start = time.perf_counter()
    pp = prior_predictive(scenario, obs, settings, model)
    t0 = time.perf_counter()
    post = enkf.enkf_update(pp.prior, pp.perturbed, obs.whiten(obs.vector_m), noise_sigma_m=1.0,
                            predicted=pp.whitened, method=settings.gain)
    pp.timings_s["update_s"] = time.perf_counter() - t0
    return ensemble_posterior(scenario, obs, settings, pp, post, "ensemble", history=None, t_start=t_start)
