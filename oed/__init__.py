"""Optimal experiment design for in-space thrust estimation (seed 001).

The linearised radial/along-track sensitivity matrix (:mod:`oed.sensitivity`), the
posterior covariance (:mod:`oed.covariance`), design criteria (:mod:`oed.criteria`) and the
IPOPT schedule optimisers with a convex-relaxation lower bound (:mod:`oed.design`,
:mod:`oed.relaxation`).  The shared scenario model lives in :mod:`oed.scenario`.
"""

from .scenario import Scenario, ScenarioError, load_scenario

__all__ = ["Scenario", "ScenarioError", "load_scenario"]
__version__ = "0.1.0"
