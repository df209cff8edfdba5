"""Optimal experiment design for in-space thrust estimation (seed 001).

The linearised radial/along-track sensitivity matrix (:mod:`oed.design.linear_model`), the
posterior covariance (:mod:`oed.design.information`), design criteria (:mod:`oed.design.criteria`) and the
IPOPT schedule optimisers with a convex-relaxation lower bound (:mod:`oed.design.local`,
:mod:`oed.design.relaxation`).  The shared scenario model lives in :mod:`oed.scenario`.

Python API:

* :func:`load_scenario` -- a built-in scenario by name or a TOML file;
* ``design(scenario, ...)`` -- the measurement-schedule optimisation of ``thrust-oed
  schedule`` (the :mod:`oed.design` package is callable; it runs
  :func:`oed.design.schedule.schedule` and returns the content of ``result.json``).

Example::

    from oed import design, load_scenario

    result = design(load_scenario("single-segment"))      # ~15 s
    print(f"thrust sigma {result['sigma_uniform']['a1']:.3f} -> {result['sigma_optimized']['a1']:.3f} um/s^2")
    # thrust sigma 0.160 -> 0.126 um/s^2
"""

from oed.scenario import Scenario, ScenarioError, load_scenario

__all__ = ["Scenario", "ScenarioError", "load_scenario", "design"]
__version__ = "0.1.0"


def __getattr__(name: str):
    if name == "design":  # loaded on first use: the optimiser imports CasADi
        import importlib

        return importlib.import_module("oed.design")
    raise AttributeError(f"module 'oed' has no attribute {name!r}")
