"""Optimal experiment design for in-space thrust estimation (seed 001).

The linearised radial/along-track sensitivity matrix (:mod:`oed.design.linear_model`), the
posterior covariance (:mod:`oed.design.information`), design criteria (:mod:`oed.design.criteria`) and the
IPOPT schedule optimisers with a convex-relaxation lower bound (:mod:`oed.design.local`,
:mod:`oed.design.relaxation`).  The shared scenario model lives in :mod:`oed.scenario`.
"""

from oed.scenario import Scenario, ScenarioError, load_scenario

__all__ = ["Scenario", "ScenarioError", "load_scenario"]
__version__ = "0.1.0"
