"""The iterative ensemble smoother (IES) on the seed 000 problem: each member's
Gauss-Newton iteration towards its own randomised-maximum-likelihood minimum with the
ensemble-average sensitivity of the current ensemble (the stochastic iterative ensemble
smoother of Evensen, Raanes, Stordal & Hove 2019, "Efficient implementation of an iterative
ensemble smoother", Algorithm 1 with the projection of their Section 2.4.3 for fewer
parameters than members; Raanes, Stordal & Evensen 2019 on its averaged sensitivity),
written in parameter space since p = 8 << N.

Member j keeps its prior draw ``x0_j``, its measurement perturbation ``e_j`` (those of the
prior predictive, whitened) and its process-noise path ``n_j`` (draw 0, the prior
predictive's), so ``g_j(x) = f(x; n_j)`` is a fixed function, and minimises

    J_j(x) = |x - x0_j|^2_{P0^-1} + |y - e_j - g_j(x)|^2_{(I + C_n)^-1}

(whitened measurements, ``P0`` the prior ensemble's covariance).  Iteration i propagates the
current ensemble ``X_i`` (the first reuses the prior predictive) and takes

    G_i   = the average sensitivity (d x q): on the prior, the least-squares regression of the
            centred Y_0 on the centred X_0; after, the secant of every member's own step,
            least squares of Y_i - Y_(i-1) on X_i - X_(i-1) (the members' modelling-error
            paths cancel in it: :func:`secant_sensitivity`)
    C_n,i = cov(Y_i - mean - (X_i - mean) G_i^T)     (what the parameters do not explain:
                                                      the modelling error at X_i)
    K_i   = P0 G_i^T (G_i P0 G_i^T + C_n,i + I)^-1
    x_j  <- x_j + gamma (x0_j + K_i (y - e_j - Y_i,j + G_i (x_j - x0_j)) - x_j)

The first iteration is exactly seed 000's single update with the ``"svd"`` gain
(``G P0 G^T + C_n = cov(Y)``); the following ones re-take the sensitivity and the
modelling error on the shrunken ensemble, as the linearised fit takes them at its estimate
(on the hidden 12 h arc the second has the secant over the prior-to-posterior jump, the third
the local one, and the fourth steps 1e-3 sigma).
It stops when no parameter's RMS member step is above ``STEP_TOLERANCE`` of its posterior
sigma (converged), or after ``settings.iterations`` iterations (not converged: said on
stderr, in ``extra`` and in the verdict).  After a larger step the next step is first taken
for a tenth of the members only (:data:`CHECK_FRACTION`; they are independent draws, with
their own noise paths), with the same gain: if none of those is above the tolerance the
ensemble is converged without another full propagation (seed 000's arc: three propagations
of 2500 members and one of 250 instead of four full ones).  The prior predictive, its NIS and the posterior
summary are those of :mod:`inference.estimation.ensemble`.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from inference.estimation.ensemble import (
    ensemble_posterior,
    prior_predictive,
    propagate_ensemble,
)
from inference.estimation.observations import Observations
from inference.estimation.posterior import Posterior
from inference.estimation.settings import EstimationSettings
from oed.scenario import Scenario

__all__ = ["STEP_TOLERANCE", "CHECK_FRACTION", "CHECK_MEMBERS_MIN", "STEP_LENGTH", "IESResult", "secant_sensitivity",
           "central_sensitivity", "ies_gain", "ies_step", "ies_iterate", "ies"]

STEP_TOLERANCE = 0.1
"""Converged when every parameter's RMS member step is below this fraction of its sigma."""
CHECK_FRACTION, CHECK_MEMBERS_MIN = 0.1, 64
"""The members whose next step decides convergence before a full iteration: a tenth, >= 64."""
STEP_LENGTH = 1.0
"""Gauss-Newton step length gamma (1: the full step; halved after a step that raised the misfit)."""


def secant_sensitivity(dX, dY) -> np.ndarray:
    """The average sensitivity from each member's own change between two iterations.

    Every member keeps its modelling-error path, so ``dY_j = f(x_j'; n_j) - f(x_j; n_j)``
    holds no modelling error to first order: the least-squares ``G`` of ``dY = dX G^T``
    (no intercept) is noise-free where a regression of one ensemble's predictions on its
    parameters carries the modelling error's spread (a relative error of ``sqrt(d / N)`` in
    the metric of the data on a posterior-wide ensemble: 0.5 for 219 components and 1000
    members, which stalls the iteration at half-sigma steps and widens the posterior by 10 %).

    Args:
        dX: ``(N, q)`` member steps of the free parameters; dY: ``(N, d)`` their changes of the
            whitened predictions.

    Returns:
        ``G`` of shape ``(d, q)``.
    """
    with threadpool_limits(1, user_api="blas"):
        return np.linalg.lstsq(np.asarray(dX, dtype=float), np.asarray(dY, dtype=float), rcond=None)[0].T


def ies_gain(X, Y, P0, *, free=None, G=None) -> tuple[np.ndarray, np.ndarray]:
    """The average sensitivity of the ensemble and the gain of one IES iteration.

    Args:
        X: ``(N, p)`` current parameter ensemble.
        Y: ``(N, d)`` its whitened predictions (measurement noise ``N(0, I)``), each member with
            its own modelling-error path.
        P0: ``(q, q)`` prior covariance of the free parameters.
        free: ``(p,)`` booleans, the parameters estimated (default all).
        G: ``(d, q)`` the sensitivity (:func:`secant_sensitivity`); default the least-squares
            regression of ``Y`` on the free columns of ``X``.

    Returns:
        ``(G (d, q), K (q, d))``: ``K = P0 G^T (G P0 G^T + C_n + I)^-1`` with ``C_n`` the
        covariance (``N - 1``) of what ``G`` leaves of the centred ``Y``, computed through a thin
        SVD (Woodbury), so ``d > N`` is fine.  Without ``G``, ``G P0 G^T + C_n = cov(Y)`` on
        the prior ensemble and ``K`` is seed 000's gain (:func:`inference.estimation.enkf.kalman_gain`).
    """
    X, Y = np.asarray(X, dtype=float), np.asarray(Y, dtype=float)
    free = np.ones(X.shape[1], bool) if free is None else np.asarray(free, bool)
    N = X.shape[0]
    A = X[:, free] - X[:, free].mean(axis=0)
    B = Y - Y.mean(axis=0)
    with threadpool_limits(1, user_api="blas"):  # small factorisations (enkf.kalman_gain)
        Gt = np.linalg.lstsq(A, B, rcond=None)[0] if G is None else np.asarray(G, dtype=float).T  # (q, d)
        E = B - A @ Gt
        L = np.linalg.cholesky(np.atleast_2d(P0))
        # G P0 G^T + C_n = M^T M with M = [L^T G^T ; E / sqrt(N - 1)]
        M = np.vstack([L.T @ Gt, E / np.sqrt(N - 1.0)])
        _, w, Vt = np.linalg.svd(M, full_matrices=False)
        C = np.atleast_2d(P0) @ Gt  # (q, d)
        K = C - ((C @ Vt.T) * (w**2 / (w**2 + 1.0))) @ Vt
    return Gt.T, K


def _gn_target(X, X0, Y, D, G, K, free) -> np.ndarray:
    """Every member's Gauss-Newton point ``x0_j + K (d_j - y_j + G (x_j - x0_j))`` (free columns)."""
    return X0[:, free] + (np.asarray(D) - np.asarray(Y) + (X[:, free] - X0[:, free]) @ G.T) @ K.T


def ies_step(X, X0, Y, D, P0, *, free=None, G=None, step_length: float = 1.0, gain: bool = False):
    """One IES iteration: every member's Gauss-Newton step with the ensemble's average sensitivity.

    Args:
        X: ``(N, p)`` current ensemble; X0: ``(N, p)`` the prior ensemble.
        Y: ``(N, d)`` whitened predictions at ``X``; D: ``(N, d)`` each member's perturbed
            data ``y - e_j`` (whitened).
        P0: ``(q, q)`` prior covariance of the free parameters; free, G: as :func:`ies_gain`.
        step_length: gamma in (0, 1].
        gain: also return ``(G, K)`` of :func:`ies_gain`.

    Returns:
        ``(N, p)`` the next ensemble (fixed parameters unchanged), with ``(G, K)`` if ``gain``.
    """
    X, X0 = np.asarray(X, dtype=float), np.asarray(X0, dtype=float)
    free = np.ones(X.shape[1], bool) if free is None else np.asarray(free, bool)
    G, K = ies_gain(X, Y, P0, free=free, G=G)
    out = X.copy()
    out[:, free] = X[:, free] + step_length * (_gn_target(X, X0, Y, D, G, K, free) - X[:, free])
    return (out, (G, K)) if gain else out


def _step_in_sigma(new, old, free) -> np.ndarray:
    """Per free parameter: RMS over members of ``new - old``, in units of ``new``'s sigma."""
    d = (new - old)[:, free]
    s = new[:, free].std(axis=0, ddof=1)
    return np.sqrt(np.mean(d**2, axis=0)) / np.where(s > 0, s, np.inf)


@dataclass
class IESResult:
    """The outcome of :func:`ies_iterate`: the final ensemble, one history entry per
    iteration, whether the steps fell below the tolerance, and how it ended (a sentence)."""

    ensemble: np.ndarray
    history: list
    converged: bool
    status: str


def central_sensitivity(predict, X, free) -> np.ndarray:
    """The sensitivity at the ensemble mean by central differences of one sigma of the
    ensemble per free parameter: ``2 q`` noise-free predictions.

    Args:
        predict: ``predict(P) -> (2q, d)`` whitened noise-free predictions of the rows ``P``.
        X: ``(N, p)`` the ensemble; free: ``(p,)`` booleans (default all).

    Returns:
        ``G`` of shape ``(d, q)``.
    """
    X = np.asarray(X, dtype=float)
    idx = np.flatnonzero(np.ones(X.shape[1], bool) if free is None else free)
    m, s = X.mean(axis=0), X[:, idx].std(axis=0, ddof=1)
    P = np.tile(m, (2 * idx.size, 1))
    for k, (i, h) in enumerate(zip(idx, s)):
        P[2 * k, i] += h
        P[2 * k + 1, i] -= h
    Yp = np.asarray(predict(P), dtype=float)
    return ((Yp[0::2] - Yp[1::2]) / (2.0 * s[:, None])).T


def ies_iterate(X0, Y0, D, forward, *, free=None, names=None, max_iter: int = 4,
                tolerance: float = STEP_TOLERANCE, sensitivity=None, check=None,
                check_members: int = 0) -> IESResult:
    """The IES iteration on arrays (module docstring).

    Args:
        X0: ``(N, p)`` prior ensemble; Y0: ``(N, d)`` its whitened predictions.
        D: ``(N, d)`` each member's perturbed data ``y - e_j``, whitened.
        forward: ``forward(X, iteration) -> (N, d)`` whitened predictions of ``X``, each
            member with the modelling-error path it had in ``Y0``.
        free: ``(p,)`` booleans, the estimated parameters (default all).
        names: parameter names for the history (default ``p0``, ``p1``, ...).
        max_iter: iteration limit (iteration 1 is the single update, propagation-free).
        tolerance: converged when every free parameter's RMS member step is below this many sigmas.
        sensitivity: ``sensitivity(X, iteration) -> (d, q)`` the average sensitivity of the
            ensemble ``X`` from the second iteration on (e.g. :func:`central_sensitivity`);
            default :func:`secant_sensitivity` of the members' last steps.
        check: ``check(X[:n], iteration) -> (n, d)`` whitened predictions of the first
            ``check_members`` members (their own modelling-error paths): from the second
            iteration on, a step above the tolerance is followed by these members' next step
            with the same gain, and the iteration stops, converged, if none is above it: the
            cost of ``n`` members instead of ``N`` for the last iteration.
        check_members: ``n``.

    Returns:
        :class:`IESResult`.
    """
    X0 = np.asarray(X0, dtype=float)
    free = np.ones(X0.shape[1], bool) if free is None else np.asarray(free, bool)
    names = [f"p{i}" for i in range(X0.shape[1])] if names is None else list(names)
    names = [n for n, f in zip(names, free) if f]
    P0 = np.atleast_2d(np.cov(X0[:, free], rowvar=False))
    X, Y, X_prev, Y_prev = X0, np.asarray(Y0, dtype=float), None, None
    gamma, history, converged, last = STEP_LENGTH, [], False, None
    for it in range(max_iter):
        if it > 0:
            Y = np.asarray(forward(X, it), dtype=float)
        misfit = float(np.mean(np.sum((D - Y) ** 2, axis=1)))
        if last is not None and misfit > last:
            gamma *= 0.5  # the last step raised the members' mean misfit: shorten the next
        last = misfit
        if it == 0:
            G, how = None, "prior regression"
        elif sensitivity is None:
            G, how = secant_sensitivity((X - X_prev)[:, free], Y - Y_prev), "member secant"
        else:
            G, how = np.asarray(sensitivity(X, it), dtype=float), "given"
        new, (G, K) = ies_step(X, X0, Y, D, P0, free=free, G=G, step_length=gamma, gain=True)
        step = _step_in_sigma(new, X, free)
        shift = np.abs(new[:, free].mean(axis=0) - X[:, free].mean(axis=0)) / new[:, free].std(axis=0, ddof=1)
        history.append({"iteration": it + 1, "propagated": it > 0, "step_length": gamma,
                        "member_misfit": misfit / Y.shape[1], "sensitivity": how,
                        "step_sigma": dict(zip(names, map(float, step))), "mean_shift_sigma": float(np.max(shift))})
        X_prev, Y_prev, X = X, Y, new
        if it > 0 and float(np.max(step)) < tolerance:
            converged = True
            break
        if it > 0 and check is not None:
            # the next step of the first n members (a random subset: the members are independent
            # draws), with this iteration's sensitivity and gain, before propagating them all
            n = min(int(check_members), X.shape[0])
            Yc = np.asarray(check(X[:n], it), dtype=float)
            nxt = _gn_target(X[:n], X0[:n], Yc, D[:n], G, K, free)
            sd = X[:, free].std(axis=0, ddof=1)
            cstep = np.sqrt(np.mean((nxt - X[:n, free]) ** 2, axis=0)) / np.where(sd > 0, sd, np.inf)
            history[-1]["check"] = {"members": n, "step_sigma": dict(zip(names, map(float, cstep)))}
            if float(np.max(cstep)) < tolerance:
                converged = True
                break
    last = history[-1].get("check", history[-1])
    worst = max(last["step_sigma"].items(), key=lambda kv: kv[1])
    n = len(history)
    status = ("converged" if converged else
              f"iteration limit: after {n} iteration{'s' * (n != 1)} the {worst[0]} step is still "
              f"{worst[1]:.2g} sigma (tolerance {tolerance:g})")
    return IESResult(X, history, converged, status)


def ies(scenario: Scenario, obs: Observations, settings: EstimationSettings, model=None) -> Posterior:
    """The iterative ensemble smoother, at most ``settings.iterations`` iterations.

    Args:
        scenario, obs, settings, model: as for :func:`inference.estimation.ensemble.ensemble_kalman`.

    Returns:
        :class:`Posterior` of method ``"ies"``; ``history`` has one entry per iteration
        (``iteration``, ``propagated``, ``step_length``, ``misfit_rms_m``: RMS of
        ``lambda* - mean(f)`` before the update, ``member_misfit``: the members' mean
        ``|y - e_j - f_j|^2`` per component, whitened, ``sensitivity``, ``step_sigma``: per
        parameter the RMS member step in posterior sigmas, ``mean_shift_sigma``: the largest
        shift of a mean, same unit); ``extra`` has ``iterations``, ``converged``,
        ``ies_status`` and ``step_tolerance``.  Not converged: a warning on stderr and a
        FAILED verdict.
    """
    t_start = time.perf_counter()
    pp = prior_predictive(scenario, obs, settings, model)
    free = np.array([k != "fixed" for k in pp.spec.kinds])
    D = obs.whiten(obs.vector_m) - (pp.perturbed - pp.whitened)  # each member keeps its perturbation
    rms = [float(np.sqrt(np.mean((obs.vector_m - pp.predicted.mean(axis=0)) ** 2)))]

    def forward(X, it):
        t0 = time.perf_counter()  # the process-noise path of each member: draw 0, the prior predictive's
        F = propagate_ensemble(pp.forward, X, settings.chunk_size, pp.noise, settings.progress,
                               f"IES {it + 1}/{settings.iterations}", stream=0)
        pp.timings_s[f"propagation_{it + 1}_s"] = time.perf_counter() - t0
        rms.append(float(np.sqrt(np.mean((obs.vector_m - F.mean(axis=0)) ** 2))))
        return obs.whiten(F)

    def sensitivity(X, it):  # noise-free central differences about the mean (the cost of 2q members)
        return central_sensitivity(lambda P: obs.whiten(propagate_ensemble(pp.forward, P, settings.chunk_size, None,
                                                                           False, "")), X, free)

    t0 = time.perf_counter()
    def check(Xn, it):  # members 0..n-1 have the same noise paths in a shorter ensemble
        t0 = time.perf_counter()
        F = propagate_ensemble(pp.forward, Xn, settings.chunk_size, pp.noise, False, "", stream=0)
        pp.timings_s[f"check_{it + 1}_s"] = time.perf_counter() - t0
        return obs.whiten(F)

    res = ies_iterate(pp.prior, pp.whitened, D, forward, free=free, names=pp.forward.parameter_names,
                      max_iter=settings.iterations, sensitivity=sensitivity, check=check,
                      check_members=max(CHECK_MEMBERS_MIN, int(round(CHECK_FRACTION * pp.prior.shape[0]))))
    pp.timings_s["iterations_s"] = time.perf_counter() - t0
    for h, r in zip(res.history, rms):
        h["misfit_rms_m"] = r
    if not res.converged:
        print(f"warning: ies did not converge ({res.status}; more with --iterations)", file=sys.stderr)
    post = ensemble_posterior(scenario, obs, settings, pp, res.ensemble, "ies", history=res.history,
                              t_start=t_start, converged=res.converged,
                              fit_status=f"iterative ensemble smoother, {res.status}")
    post.extra.update(iterations=len(res.history), converged=res.converged, ies_status=res.status,
                      step_tolerance=STEP_TOLERANCE)
    return post
