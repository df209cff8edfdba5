"""The posterior a long campaign's plan will give, at linear cost in the arc: the full-model
prediction on the chained modelling-error covariance the linearised fit uses.

The dense full model (:mod:`inference.information.model`) holds the node-state covariance of
the whole arc, ``(6 N)^2`` numbers: ~51 GB for a week of 60 s steps.  The linearised fit of
such an arc whitens with the chained covariance instead (:mod:`inference.estimation.chained`:
chunks of :data:`~inference.estimation.chained.CHAIN_ARC_H` whose modelling errors are
independent, carried across the joins by the orbit), and its error bar is

    P = (J^T R^-1 J + P0^-1)^-1                    (seed 001 Eq. 6 with the chained R)

with ``J`` (central differences of the propagator,
:class:`~inference.estimation.chained.DifferencedJacobian`) and ``R`` linearised at the estimate.  Before the data exist the same formula at the
nominal trajectory (the scenario's orbit, its planned thrusts, the drag prior's centre) is the
prediction: the fit's own covariance, so the two agree to the linearisation (checked against
the fit on brahe truth in ``tests/information/test_chained_prediction.py``).  The cost is one
propagation with sensitivities and one pass of the chunk filter: linear in the arc.  The formula
and its pieces are :mod:`inference.information.chained_information`, shared with the in-flight
prediction of the rest of a campaign (:mod:`inference.information.remaining_plan`).

This predicts a plan; it does not optimise one (the measurement-time and firing gradients of
the chained R are not implemented).
"""

from __future__ import annotations

import time

import numpy as np

from inference.estimation.chained import chunk_bounds, no_step_noise
from inference.estimation.priors import prior_spec
from inference.information.chained_information import (
    PlanInformation,
    SharedStepCovariance,
    chunk_grids,
    whitened_rows,
)

__all__ = ["predict_chained"]


def predict_chained(scenario, times_s=None, *, degree=None, step_s=None, compiled: bool = True) -> dict:
    """Predicted posterior of the estimated parameters for a plan (module docstring).

    Args:
        scenario: :class:`oed.scenario.Scenario` with its modelling error resolved (kernels, or
            ``error_series`` of the empirical covariance).
        times_s: measurement times, s from the epoch (default: the scenario's uniform schedule).
        degree, step_s, compiled: the dynamics' gravity degree, step and compilation (default:
            the scenario's ``[inference]``).

    Returns:
        dict: ``parameters``, ``sigma`` (name -> 1-sigma), ``covariance``, ``prior_sigma``,
        ``measurements``, ``chunks``, ``representation`` and ``wall_time_s``.

    Raises:
        ValueError: fewer than two measurement times, or times outside the arc.
    """
    from inference.dynamics.linearization import Linearization

    t0 = time.perf_counter()
    tau = scenario.uniform_times_s() if times_s is None else np.asarray(times_s, dtype=float).reshape(-1)
    T = scenario.maneuver.duration_s
    if tau.size < 2:
        raise ValueError(f"times_s: expected at least two measurement times, got {tau.size}")
    if tau.min() < 0 or tau.max() > T + 1e-6 or np.any(np.diff(tau) <= 0):
        raise ValueError(f"times_s: expected increasing times within the arc [0, {T:g}] s")
    inf = scenario.inference
    lin = Linearization(scenario, tau, effects=(), degree=inf.gravity_degree if degree is None else degree,
                        step_s=inf.step_s if step_s is None else step_s, compiled=compiled)
    names = list(lin.parameter_names)
    psi = lin.nominal_psi()
    spec = prior_spec(scenario, tau[:2], lin.trajectory(psi)[lin.grid.measurement_index[:2], :3], names=names)
    psi[names.index("drag")] = spec.center[names.index("drag")]  # the drag prior's centre, not zero
    # the fit's Jacobian: central differences of the propagator (the variational one is off on days)
    free = np.array([k != "fixed" for k in spec.kinds])
    fi = np.nonzero(free)[0]
    scales = spec.sigma[fi]
    sigma_m = scenario.measurements.sigma_m
    fix_cov = np.broadcast_to(np.eye(3) * sigma_m**2, (tau.size, 3, 3)).copy()
    bounds = chunk_bounds(lin.grid.nodes_s)
    step_cov = (SharedStepCovariance(lin.step_covariance, chunk_grids(lin.grid.nodes_s, bounds), scenario)
                if inf.process_noise else no_step_noise)
    Z = whitened_rows(lin, scenario, tau, psi, fi, scales, fix_cov, bounds, step_cov)
    cov_f = PlanInformation(np.eye(fi.size), Z, tau, scales).covariance()  # the prior's information is I in scaled units
    cov = np.zeros((len(names), len(names)))
    cov[np.ix_(free, free)] = cov_f
    sig = np.sqrt(np.diag(cov))
    return {
        "parameters": names,
        "sigma": {n: float(s) for n, s, f in zip(names, sig, free) if f},
        "prior_sigma": {n: float(s) for n, s, f in zip(names, spec.sigma, free) if f},
        "covariance": cov,
        "measurements": int(tau.size),
        "measurement_times_s": tau,
        "chunks": len(bounds) - 1,
        "representation": "chained" if len(bounds) > 2 else "dense (one chunk)",
        "wall_time_s": time.perf_counter() - t0,
    }
