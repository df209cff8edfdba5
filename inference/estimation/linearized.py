"""Linearised posterior and the classical batch least-squares fit.

``method="linearized"``: a damped Gauss-Newton (Levenberg-Marquardt) fit of
psi = [x0, y0, z0, vx0, vy0, vz0, drag, a1..an] on the full CasADi dynamics (seed 000,
Eq. 9), with forward sensitivities from :class:`inference.dynamics.linearization.Linearization`.
The Gaussian-process modelling error of seed 000 Sections 5-6 enters the measurement
covariance exactly through the sensitivity of the positions to the accelerations along
the trajectory (no sampling):

    R = sigma^2 I + J_n Sigma_n J_n^T,     J_n = d positions / d noise

with Sigma_n the covariance of the step-averaged process (the same noise the ensemble
method samples).  R is evaluated at the prior centre, the fit is made, R is re-evaluated at
the estimate and the fit repeated.  Priors: Gaussian ones as given; **uniform priors are
moment-matched** to the Gaussian of the same mean and variance (width / sqrt(12)) and enter
as pseudo-observations, so the posterior is ``(J^T R^-1 J + P^-1)^-1`` at the optimum.  For
the seed 000 defaults (uniform velocity, drag in [0, 7], thrust in [0, 40] um/s^2) the data
dominate and the difference to a flat-within-bounds prior is negligible.

``method="batch"``: the same fit with ``R = sigma^2 I`` - the batch least squares a GMAT or
Orekit user runs when modelling error is ignored (seed 000 argues it is over-confident).

Both return the :class:`inference.estimation.posterior.Posterior` of the ensemble method; its
``ensemble`` is a seeded Gaussian sample of the posterior (for the figures and quantiles),
while the mean, sigma and covariance are the exact Gauss-Newton ones.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from scipy import stats

from oed.scenario import load_scenario

__all__ = ["GaussNewtonResult", "damped_gauss_newton", "linearized"]


@dataclass
class GaussNewtonResult:
    x: object
    z: np.ndarray
    Ja: np.ndarray
    cost: float
    extra: object
    iterations: int
    converged: bool
    history: list = field(default_factory=list)


def damped_gauss_newton(assemble, apply, x0, *, max_iter: int = 30, step_tol: float = 1e-5,
                        cost_rtol: float = 1e-7, decrement_tol: float = 1e-4) -> GaussNewtonResult:
    """Levenberg-Marquardt on a whitened least-squares problem ``min |z(x)|^2``.

    Args:
        assemble: ``x -> (z, Ja, cost, extra)``: whitened augmented residual, its Jacobian
            with respect to the scaled parameters (``dz/ddelta`` with the sign such that
            the Gauss-Newton step is ``solve(Ja^T Ja, Ja^T z)``), ``cost = z @ z`` (or the
            part to minimise) and anything to carry along.
        apply: ``(x, delta) -> x_new`` for a scaled step ``delta``.
        x0: start.
        max_iter: iteration limit (the result says whether it converged).
        step_tol, cost_rtol: stop after a step below ``step_tol`` (scaled units) or a
            relative cost decrease below ``cost_rtol``.
        decrement_tol: stop before evaluating when the undamped Gauss-Newton step would
            lower the cost by less than this (chi-square units: 1e-4 moves the estimate by
            about 0.01 sigma), which saves the futile damped retries at the optimum.

    Returns:
        :class:`GaussNewtonResult` with the per-iteration history ``(cost, damping)``.
    """
    x = x0
    z, Ja, cost, extra = assemble(x)
    lam = 1e-3
    history = [{"iteration": 0, "cost": cost, "damping": None}]
    converged = False
    it = 0
    for it in range(1, max_iter + 1):
        g = Ja.T @ z
        H = Ja.T @ Ja
        dH = np.diag(H).copy()
        dH[dH <= 0] = 1.0
        try:
            full = np.linalg.solve(H, g)
            if float(g @ full) < decrement_tol:
                # at the optimum to within the tolerance: one undamped step lands on it (exactly
                # for a linear model), then stop without the futile damped retries
                x_n = apply(x, full)
                z_n, Ja_n, cost_n, extra_n = assemble(x_n)
                if cost_n <= cost:
                    x, z, Ja, cost, extra = x_n, z_n, Ja_n, cost_n, extra_n
                    history.append({"iteration": it, "cost": cost, "damping": 0.0,
                                    "max_step": float(np.max(np.abs(full)))})
                converged = True
                break
        except np.linalg.LinAlgError:
            pass
        improved = False
        for _ in range(12):
            try:
                delta = np.linalg.solve(H + lam * np.diag(dH), g)
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            x_n = apply(x, delta)
            z_n, Ja_n, cost_n, extra_n = assemble(x_n)
            if cost_n <= cost:
                improved = True
                break
            lam *= 10.0
        if not improved:
            converged = True  # no decrease possible: at the minimum to rounding
            break
        dcost = cost - cost_n
        x, z, Ja, cost, extra = x_n, z_n, Ja_n, cost_n, extra_n
        history.append({"iteration": it, "cost": cost, "damping": lam, "max_step": float(np.max(np.abs(delta)))})
        lam = max(lam / 10.0, 1e-9)
        if np.max(np.abs(delta)) < step_tol or dcost < cost_rtol * max(cost, 1.0):
            converged = True
            break
    return GaussNewtonResult(x, z, Ja, cost, extra, it, converged, history)


def _gaussian_summary(mean, cov):
    from inference.estimation.enkf import QUANTILE_LEVELS, EnsembleSummary

    sigma = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    corr = cov / np.outer(sigma, sigma)
    q = np.array([mean + stats.norm.ppf(lv) * sigma for lv in QUANTILE_LEVELS])
    return EnsembleSummary(mean=mean, sigma=sigma, covariance=cov, correlation=corr,
                           quantile_levels=tuple(QUANTILE_LEVELS), quantiles=q)


def linearized(scenario, measurements, *, modelling_error: bool = True, degree: int | None = None,
               step_s: float | None = None, seed: int | None = None, samples: int = 2000,
               max_iter: int = 30, linearization=None):
    """Linearised posterior (``modelling_error=True``) or batch least squares (``False``).

    Args:
        scenario: :class:`oed.scenario.Scenario` or a name/path.
        measurements: ``times_s`` (m,) and ``positions_m`` (m, 3) GCRF.
        modelling_error: carry the GP modelling error in R (linearized) or not (batch).
        degree, step_s: model gravity degree and step (default the scenario's).
        seed: seed of the Gaussian sample stored as ``ensemble``.
        samples: size of that sample.
        max_iter: Gauss-Newton iterations per fit.
        linearization: a ready :class:`inference.dynamics.linearization.Linearization` for these times.

    Returns:
        :class:`inference.estimation.posterior.Posterior` (method ``"linearized"`` or ``"batch"``) with the
        iteration history in ``extra["history"]``.
    """
    from inference.dynamics.linearization import Linearization
    from inference.estimation.ensemble import check_measurements, measurement_vector
    from inference.estimation.posterior import Posterior
    from inference.estimation.priors import prior_spec

    t_start = time.perf_counter()
    sc = load_scenario(scenario)
    s = sc.inference
    times = np.asarray(measurements.times_s, dtype=float).reshape(-1)
    pos = np.asarray(measurements.positions_m, dtype=float)
    check_measurements(sc, times, pos, getattr(measurements, "source", "measurements"))
    sigma = float(sc.measurements.sigma_m)
    timings = {}
    t0 = time.perf_counter()
    lin = linearization or Linearization(sc, times, effects=(), degree=degree,
                                         step_s=s.step_s if step_s is None else step_s)
    timings["linearization_build_s"] = time.perf_counter() - t0
    names = list(lin.parameter_names)
    spec = prior_spec(sc, times, pos, names=names)
    free = np.array([k != "fixed" for k in spec.kinds])
    fi = np.nonzero(free)[0]
    scales = spec.sigma[fi]
    mu, sd = spec.center.copy(), spec.sigma.copy()
    y = measurement_vector(pos)
    method = "linearized" if modelling_error else "batch"

    def fit(psi0, L):
        def assemble(psi):
            p, Jp, _ = lin.evaluate(psi)
            r = y - measurement_vector(p)
            zw = scipy.linalg.solve_triangular(L, r, lower=True)
            Jw = scipy.linalg.solve_triangular(L, Jp[:, fi] * scales[None, :], lower=True)
            zp = (mu[fi] - psi[fi]) / sd[fi]
            Ja = np.vstack([Jw, np.diag(scales / sd[fi])])
            z = np.concatenate([zw, zp])
            return z, Ja, float(z @ z), {"chi2": float(zw @ zw), "residual_m": r}

        def apply(psi, delta):
            out = psi.copy()
            out[fi] += delta * scales
            return out

        return damped_gauss_newton(assemble, apply, psi0, max_iter=max_iter)

    t0 = time.perf_counter()
    psi = spec.center.copy()
    histories = []
    passes = 2 if modelling_error else 1
    for k in range(passes):
        if modelling_error:
            R = lin.noise_covariance(psi, sigma_m=sigma)
            L = scipy.linalg.cholesky(R, lower=True)
        else:
            L = np.eye(y.size) * sigma
        res = fit(psi, L)
        psi = res.x
        histories.append(res.history)
    timings["fit_s"] = time.perf_counter() - t0
    H = res.Ja.T @ res.Ja
    cov_s = np.linalg.inv(H)
    cov = np.zeros((len(names), len(names)))
    cov[np.ix_(fi, fi)] = cov_s * scales[:, None] * scales[None, :]
    summary = _gaussian_summary(psi, cov)
    rng = np.random.default_rng(s.seed if seed is None else seed)
    ens = rng.multivariate_normal(psi, cov, size=samples, method="cholesky") if samples else psi[None, :]
    m = times.size
    chi2 = res.extra["chi2"]
    dof = 3 * m - fi.size
    fit_stats = {
        "chi2": chi2, "dof": dof, "chi2_per_dof": chi2 / dof,
        "chi2_per_dof_bounds_95": [float(stats.chi2.ppf(0.025, dof) / dof), float(stats.chi2.ppf(0.975, dof) / dof)],
        "metric": "sigma^2 I + GP modelling error" if modelling_error else "sigma^2 I",
    }
    from oed.frames import inertial_to_rsw

    states = lin.trajectory(psi)[lin.grid.measurement_index]
    r_xyz = res.extra["residual_m"].reshape(3, m).T           # Eq. 3 order -> (m, 3)
    resid_rsw = inertial_to_rsw(states[:, :3], states[:, 3:], r_xyz)
    fit_stats["rms_rsw_m"] = np.sqrt(np.mean(resid_rsw**2, axis=0))
    wall = time.perf_counter() - t_start
    return Posterior(
        scenario_name=sc.name, parameters=names, ensemble=ens, summary=summary, nis=None,
        seed=int(s.seed if seed is None else seed), method=method, wall_time_s=wall, measurement_count=m,
        prior={**spec.to_dict(), "treatment": "uniform priors moment-matched to Gaussians"},
        timings_s=timings, fit=fit_stats, residuals={"times_s": times, "residual_rsw_m": resid_rsw},
        extra={"history": histories, "converged": bool(res.converged), "iterations": res.iterations,
               "gravity_degree": getattr(lin, "degree", degree), "process_noise_in_R": bool(modelling_error),
               "noise_sigma_m": sigma},
    )
