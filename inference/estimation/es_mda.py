"""The ensemble smoother with multiple data assimilation (ES-MDA, Emerick & Reynolds 2013)
on the seed 000 problem: ``n_a`` ensemble Kalman updates of the form of seed 000 Eq. 7,

    Psi^(k+1) = Psi^(k) - K_k (Lam_k - lambda*),   Lam_k = f(Psi^(k); sqrt(alpha) n_k) + sqrt(alpha) nu_k,

with the measurement noise (whitened, :meth:`inference.estimation.observations.Observations.whiten`)
and the process noise (Section 5, Eq. 10) inflated by
``alpha = n_a`` (so that the inflations satisfy ``sum 1/alpha = 1``) and a re-propagation of
the current ensemble before each update (update k uses process-noise draw k + 1).  It copes
better than the single update with the nonlinearity of long arcs, at ``n_a`` propagations.
The prior predictive, its NIS and the posterior summary are those of
:mod:`inference.estimation.ensemble`.
"""

from __future__ import annotations

import math
import time

import numpy as np

from inference.estimation import enkf
from inference.estimation.ensemble import (
    ensemble_posterior,
    prior_predictive,
    propagate_ensemble,
)
from inference.estimation.observations import Observations
from inference.estimation.posterior import Posterior
from inference.estimation.settings import EstimationSettings
from oed.scenario import Scenario

__all__ = ["es_mda"]


def es_mda(scenario: Scenario, obs: Observations, settings: EstimationSettings, model=None) -> Posterior:
    """ES-MDA with ``settings.iterations`` updates.

    Args:
        scenario, obs, settings, model: as for :func:`inference.estimation.ensemble.ensemble_kalman`
            (``settings.iterations`` is ``n_a``).

    Returns:
        :class:`Posterior` of method ``"es-mda"``; ``history`` has one entry per update
        (``iteration``, ``alpha``, ``propagated``: whether the ensemble was re-propagated,
        ``misfit_rms_m``: RMS of ``lambda* - mean(f)`` before the update).
    """
    t_start = time.perf_counter()
    pp = prior_predictive(scenario, obs, settings, model)
    n_a = settings.iterations
    alpha = float(n_a)
    s_inf = math.sqrt(alpha)  # whitened noise N(0, alpha I)
    yw = obs.whiten(obs.vector_m)
    post, F = pp.prior, pp.predicted
    history = []
    for it in range(n_a):
        t0 = time.perf_counter()
        # the first update reuses the prior predictive unless its process noise must be inflated
        propagated = it > 0 or (alpha != 1.0 and pp.noise is not None)
        if propagated:
            F = propagate_ensemble(pp.forward, post, settings.chunk_size, pp.noise, settings.progress,
                                   f"ES-MDA {it + 1}/{n_a}", stream=it + 1, noise_scale=math.sqrt(alpha))
        pp.timings_s[f"propagation_{it + 1}_s"] = time.perf_counter() - t0
        history.append({"iteration": it + 1, "alpha": alpha, "propagated": propagated,
                        "misfit_rms_m": float(np.sqrt(np.mean((obs.vector_m - F.mean(axis=0)) ** 2)))})
        Fw = obs.whiten(F)
        Lam = enkf.perturb(Fw, s_inf, pp.rng_perturb)
        post = enkf.enkf_update(post, Lam, yw, noise_sigma_m=s_inf, predicted=Fw, method=settings.gain)
    return ensemble_posterior(scenario, obs, settings, pp, post, "es-mda", history=history, t_start=t_start)
