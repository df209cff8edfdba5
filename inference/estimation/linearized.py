"""Linearised posterior and the classical batch least-squares fit.

``method="linearized"``: a damped Gauss-Newton (Levenberg-Marquardt) fit of
psi = [x0, y0, z0, vx0, vy0, vz0, drag, a1..an] on the full CasADi dynamics (seed 000,
Eq. 9), with forward sensitivities from :class:`inference.dynamics.linearization.Linearization`.
The Gaussian-process modelling error of seed 000 Sections 5-6 enters the measurement
covariance exactly through the sensitivity of the positions to the accelerations along
the trajectory (no sampling):

    R = R_meas + J_n Sigma_n J_n^T,     J_n = d positions / d noise

with Sigma_n the covariance of the step-averaged process (the same noise the ensemble
method samples).  R is evaluated at the prior centre, the fit is made, R is re-evaluated at
the estimate and the fit repeated.  Priors: Gaussian ones as given; **uniform priors are
moment-matched** to the Gaussian of the same mean and variance (width / sqrt(12)) and enter
as pseudo-observations, so the posterior is ``(J^T R^-1 J + P^-1)^-1`` at the optimum.  For
the seed 000 defaults (uniform velocity, drag in [0, 7], thrust in [0, 40] um/s^2) the data
dominate and the difference to a flat-within-bounds prior is negligible.

**Long arcs.**  Beyond 1.25 chunks of :data:`inference.noise.empirical.CHAIN_ARC_H` the
covariance is never held whole: the arc is chained from chunks whose modelling error is
independent (:mod:`inference.estimation.chained`), and a Kalman filter over the chunks whitens
the residual and the Jacobian at a cost linear in the arc (``posterior.json`` records the
representation in ``extra.modelling_error_covariance``); the outlier screen runs chunk by
chunk.  The fit is started by arc continuation (:mod:`inference.estimation.continuation`):
the first 16 h from the prior centre, then arcs twice as long from the previous estimate.

``method="batch"``: the same fit with ``R = R_meas`` - the batch least squares a GMAT or
Orekit user runs when modelling error is ignored (seed 000 argues it is over-confident).

``R_meas`` is the measurement noise of the data (``sigma^2 I``, or the per-fix covariances
the file gave, :class:`inference.estimation.observations.Observations`).  After the fit, the
fixes are screened for glitches in the metric ``R_meas + J_n Sigma_n J_n^T`` (for the batch
fit too) (:mod:`inference.estimation.outliers`), and the fitted states at the measurement
times get their covariance ``S P S^T`` (:mod:`inference.estimation.trajectory`).

Both return the :class:`inference.estimation.posterior.Posterior` of the ensemble method; its
``ensemble`` is a seeded Gaussian sample of the posterior (for the figures) and its
``ensemble_size`` is ``None``, while the mean, sigma, covariance and quantiles are the exact
Gauss-Newton ones.  The solver is :func:`inference.estimation.gauss_newton.damped_gauss_newton`.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from inference.estimation.chained import (CHAIN_ARC_H, ChainedWhitener, DenseWhitener, DifferencedJacobian,
                                         chunk_bounds, fix_blocks, no_step_noise)
from inference.noise.empirical import coarsen_steps, union_grid
from inference.estimation.continuation import continuation_stages
from inference.estimation.fit import fit_statistics, residual_band_rsw, time_blocks
from inference.estimation.gauss_newton import damped_gauss_newton
from inference.estimation.observations import Observations
from inference.estimation.outliers import screen_chunks, screen_fit
from inference.estimation.posterior import Posterior, gaussian_summary
from inference.estimation.priors import prior_provenance, prior_spec
from inference.estimation.settings import EstimationSettings
from inference.estimation.trajectory import fitted_trajectory
from inference.estimation.verdicts import posterior_verdict
from oed.measurements import measurement_vector, vector_rows
from oed.scenario import Scenario

__all__ = ["linearized", "batch"]


def _linearization(scenario: Scenario, obs: Observations, settings: EstimationSettings, model):
    from inference.dynamics.linearization import Linearization

    if model is None:
        return Linearization(scenario, obs.times_s, effects=(), degree=settings.degree, step_s=settings.step_s,
                             compiled=settings.compiled)
    if not isinstance(model, Linearization):
        raise ValueError(f"model: the linearized and batch fits need an inference.dynamics.linearization."
                         f"Linearization, got {type(model).__name__}")
    if model.measurement_times_s.shape != obs.times_s.shape or not np.allclose(model.measurement_times_s, obs.times_s):
        raise ValueError("model: the linearization was built for other measurement times")
    return model


def _prefix_linearization(lin, scenario: Scenario, times_s):
    """A linearization like ``lin`` (same effects, degree, step, tableau) for the fixes ``times_s``."""
    from inference.dynamics.linearization import Linearization

    return Linearization(scenario, times_s, effects=lin.effects, degree=lin.degree, step_s=lin.step_max_s,
                         compiled=lin.compiled, method=lin.method, gravity_mode=lin.gravity_mode)


def _whiten_both(obs: Observations, C) -> np.ndarray:
    """``W C W^T`` for the per-fix whitening ``W`` of ``obs`` (``C`` in Eq. 3 order)."""
    return obs.whiten(obs.whiten(C).T)


def gauss_newton_fit(scenario: Scenario, obs: Observations, settings: EstimationSettings, model=None, *,
                     modelling_error: bool) -> Posterior:
    """Linearised posterior (``modelling_error=True``) or batch least squares (``False``).

    Args:
        scenario: the scenario.
        obs: checked observations (:func:`inference.estimation.observations.observations`).
        settings: resolved settings (:meth:`EstimationSettings.resolved`): ``degree``,
            ``step_s``, ``compiled``, ``max_iter``, and ``seed`` / ``samples`` of the Gaussian sample
            stored as ``ensemble``.
        model: a ready :class:`inference.dynamics.linearization.Linearization` for
            ``obs.times_s`` (default: built from ``settings``).
        modelling_error: carry the GP modelling error in R (linearized) or not (batch).

    Returns:
        :class:`Posterior` (method ``"linearized"`` or ``"batch"``) with one Gauss-Newton
        history per pass in ``history``.
    """
    t_start = time.perf_counter()
    timings = {}
    t0 = time.perf_counter()
    lin = _linearization(scenario, obs, settings, model)
    timings["linearization_build_s"] = time.perf_counter() - t0
    names = list(lin.parameter_names)
    spec = prior_spec(scenario, obs.times_s, obs.positions_m, names=names)
    free = np.array([k != "fixed" for k in spec.kinds])
    fi = np.nonzero(free)[0]
    scales = spec.sigma[fi]
    mu, sd = spec.center.copy(), spec.sigma.copy()
    y = obs.vector_m
    method = "linearized" if modelling_error else "batch"
    chained = len(chunk_bounds(lin.grid.nodes_s)) > 2  # a long arc: linear cost (inference.estimation.chained)
    R_meas = None if chained else obs.noise_covariance()

    union: dict = {}  # the chunks' step covariance on the union of their grids, computed once per fit

    def chunk_covariance(nodes):
        """A chunk's step covariance, averaged from the one on the union of every chunk's grid
        (held once: a 24 h chunk of 60 s steps is 150 MB, and the chunks of a campaign differ in
        their switch nodes)."""
        if not union:
            nodes_all, bounds = lin.grid.nodes_s, chunk_bounds(lin.grid.nodes_s)
            fine = union_grid([nodes_all[b0:b1 + 1] - nodes_all[b0] for b0, b1 in zip(bounds[:-1], bounds[1:])])
            union.update(fine=fine, S=lin.step_covariance(fine))
        try:
            return coarsen_steps(union["S"], union["fine"], nodes)
        except ValueError:  # not a chunk of this arc's grid
            return lin.step_covariance(nodes)

    def whitener(psi, with_error: bool = modelling_error, model=None, k=None):
        """The whitening of R linearised at ``psi`` (over the first ``k`` fixes, with their
        ``model``, for a stage of the continuation: chained arcs only)."""
        if chained:
            carry = with_error and scenario.inference.process_noise
            fixes_cov = obs.covariance_m2 if k is None else obs.covariance_m2[:k]
            return ChainedWhitener(lin if model is None else model, psi, chunk_covariance if carry else no_step_noise,
                                   fixes_cov)
        R = R_meas + lin.noise_covariance(psi, include_measurement=False) if with_error else R_meas
        return DenseWhitener(R, obs.count)

    def assembler(W, model=lin, k=None):
        y_fit = y if k is None else y[vector_rows(obs.count, np.arange(k))]

        def assemble(psi):
            p, Jp, _ = model.evaluate(psi)
            r = y_fit - measurement_vector(p)
            Z = W.whiten(np.column_stack([r, Jp[:, fi] * scales[None, :]]), k)
            zw, Jw = Z[:, 0], Z[:, 1:]
            zp = (mu[fi] - psi[fi]) / sd[fi]
            Ja = np.vstack([Jw, np.diag(scales / sd[fi])])
            z = np.concatenate([zw, zp])
            return z, Ja, float(z @ z), {"chi2": float(zw @ zw), "residual_m": r}

        return assemble

    def fit(psi0, W, model=lin, k=None):
        def apply(psi, delta):
            out = psi.copy()
            out[fi] += delta * scales
            return out

        return damped_gauss_newton(assembler(W, model, k), apply, psi0, max_iter=settings.max_iter)

    t0 = time.perf_counter()
    psi = spec.center.copy()
    histories, stages = [], []
    passes = 2 if modelling_error else 1
    counts = continuation_stages(obs.times_s)
    # a chained R is linearised where each stage starts, on the stage's own fixes (cost linear in
    # the stage), and the whole arc's at the continuation's end: the prior centre's trajectory
    # strays by hundreds of km over days, and a whitening taken there stalled a 14-day fit in its
    # 256 h stage (chi^2 1.7e6, iteration limit)
    W = None if chained and len(counts) > 1 else whitener(psi)
    for k in counts[:-1]:  # arc continuation (a long arc): fit a prefix, extend, refit
        stage = _prefix_linearization(lin, scenario, obs.times_s[:k])
        res = fit(psi, whitener(psi, model=stage, k=k) if chained else W, stage, k)
        psi = res.x
        histories.append(res.history)
        stages.append({"fixes": int(k), "arc_h": float(obs.times_s[k - 1] / 3600.0), "iterations": res.iterations,
                       "converged": bool(res.converged), "chi2": res.extra["chi2"]})
    if W is None:
        W = whitener(psi)
    exact = DifferencedJacobian(lin, scenario, obs.times_s, fi, scales, len(names)) if chained and modelling_error else None
    for k in range(passes):
        if k:
            W = None  # the previous factors go before the new ones are made (1 GB on a week of 1-min fixes)
            W = whitener(psi)
        res = fit(psi, W, exact if exact is not None and k == passes - 1 else lin)
        psi = res.x
        histories.append(res.history)
    if chained and modelling_error:
        # the error bar and chi^2 from R linearised at the estimate itself.  A pass holds R where it
        # started while psi moves; the drag and thrust columns of J lie almost in the span of the
        # modelling error's Jacobian, so an R taken even 1e-3 um/s^2 away from the J it whitens
        # leaves a spurious remainder that reads as information (a week of seed 000's kernels:
        # sigma(drag) 0.045 consistent, 0.022 with R off by 1e-3 in drag)
        W = None
        W = whitener(psi)
        z, Ja, cost, extra = assembler(W, exact)(psi)
        res = dataclasses.replace(res, z=z, Ja=Ja, cost=cost, extra=extra)
    timings["fit_s"] = time.perf_counter() - t0
    H = res.Ja.T @ res.Ja
    cov_s = np.linalg.inv(H)
    cov = np.zeros((len(names), len(names)))
    cov[np.ix_(fi, fi)] = cov_s * scales[:, None] * scales[None, :]
    summary = gaussian_summary(psi, cov)
    rng = np.random.default_rng(settings.seed)
    ens = rng.multivariate_normal(psi, cov, size=settings.samples, method="cholesky")
    m = obs.count
    states, S = (a[lin.grid.measurement_index] for a in lin.node_sensitivities(psi)[:2])
    r_xyz = res.extra["residual_m"].reshape(3, m).T           # Eq. 3 order -> (m, 3)
    fit_stats, resid = fit_statistics(obs.times_s, r_xyz, states, chi2=res.extra["chi2"], free_parameters=fi.size,
                                      metric=f"{obs.metric} + GP modelling error" if modelling_error else obs.metric)
    Jp = (lin if exact is None else exact).evaluate(psi)[1][:, fi]
    t0 = time.perf_counter()
    metric = f"{obs.metric} + GP modelling error"
    if chained:  # the screen chunk by chunk; the residual band from each fix's marginal block of the fit's R
        blocks = np.zeros((m, 3, 3)) if modelling_error else obs.covariance_m2.copy()

        def recorded(chunks):  # the screen's one pass over the chunks also gives the fit's marginal blocks
            for fixes, R_cc in chunks:
                if modelling_error:
                    blocks[fixes] = fix_blocks(R_cc)
                yield fixes, R_cc

        W_total = W if modelling_error else whitener(psi, with_error=True)
        outliers = screen_chunks(obs, r_xyz, recorded(W_total.chunk_marginals()), Jp, psi, spec, free,
                                 settings.outlier_sigma, metric)
        Js = (Jp * scales[None, :]).reshape(3, m, -1).transpose(1, 0, 2)  # (m, 3, p) per fix
        resid["band_rsw_m"] = residual_band_rsw(blocks - np.einsum("mip,pq,mjq->mij", Js, cov_s, Js), states)
    else:
        # predicted residual covariance R - J P J^T = L (I - Jw H^-1 Jw^T) L^T (fit.residual_band_rsw)
        L = W.factor()
        Jw = res.Ja[: y.size]
        C = L @ (np.eye(y.size) - Jw @ cov_s @ Jw.T) @ L.T
        resid["band_rsw_m"] = residual_band_rsw(time_blocks(C, m), states)
        total = W.R if modelling_error else R_meas + lin.noise_covariance(psi, include_measurement=False)
        outliers = screen_fit(obs, r_xyz, _whiten_both(obs, total), obs.whiten(Jp.T).T, psi, spec, free,
                              settings.outlier_sigma, metric)
    timings["outliers_s"] = time.perf_counter() - t0
    prior = {**spec.to_dict(), "treatment": "uniform priors moment-matched to Gaussians", "ensemble_mean": None,
             "ensemble_sigma": None, **prior_provenance(scenario, spec)}
    verdict = posterior_verdict(method, fit_chi2=(fit_stats["chi2"], fit_stats["dof"]), prior=prior, mean=psi,
                                converged=bool(res.converged), fit_status=res.status)
    return Posterior(
        scenario_name=scenario.name, parameters=names, ensemble=ens, summary=summary, method=method,
        seed=settings.seed, ensemble_size=None, measurement_count=m, wall_time_s=time.perf_counter() - t_start,
        nis=None, prior=prior, timings_s=timings, fit=fit_stats, outliers=outliers, history=histories,
        residuals=resid, trajectory=fitted_trajectory(obs.times_s, states, S[:, :, :len(names)], cov),
        verdict=verdict, spacecraft=scenario.spacecraft,
        extra={"converged": bool(res.converged), "fit_status": res.status, "iterations": res.iterations,
               "gravity_degree": getattr(lin, "degree", settings.degree), "process_noise_in_R": bool(modelling_error),
               "continuation": stages, "modelling_error_covariance": (
                   {"representation": "chained", "chunk_h": CHAIN_ARC_H, "chunks": len(W.bounds) - 1} if chained
                   else {"representation": "dense"}),
               "noise_sigma_m": obs.sigma_m, "gaussian_samples": settings.samples, "measurement_source": obs.source,
               "nis_unavailable": "no ensemble: NIS is a diagnostic of the ensemble prior predictive"},
    )


def linearized(scenario: Scenario, obs: Observations, settings: EstimationSettings, model=None) -> Posterior:
    """Method ``"linearized"``: :func:`gauss_newton_fit` with the GP modelling error in R."""
    return gauss_newton_fit(scenario, obs, settings, model, modelling_error=True)


def batch(scenario: Scenario, obs: Observations, settings: EstimationSettings, model=None) -> Posterior:
    """Method ``"batch"``: :func:`gauss_newton_fit` with ``R = sigma^2 I`` (batch least squares)."""
    return gauss_newton_fit(scenario, obs, settings, model, modelling_error=False)
