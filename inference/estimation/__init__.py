"""Estimation of the seed 000 parameters (Eq. 4) from position measurements.

:mod:`~inference.estimation.methods` dispatches ``estimate(scenario, measurements, method,
settings) -> Posterior`` to :mod:`~inference.estimation.ensemble` (Algorithm 1),
:mod:`~inference.estimation.es_mda`, and :mod:`~inference.estimation.linearized` (linearised and
batch Gauss-Newton fits, :mod:`~inference.estimation.gauss_newton`); they share the data check
(:mod:`~inference.estimation.observations`), the priors (:mod:`~inference.estimation.priors`,
Section 6), the update (:mod:`~inference.estimation.enkf`, Eqs. 7-8), the fit statistics
(:mod:`~inference.estimation.fit`) and the result (:mod:`~inference.estimation.posterior`).
"""
