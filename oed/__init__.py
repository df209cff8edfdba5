"""Optimal experiment design for in-space thrust estimation (seed 001).

The linearised radial/along-track sensitivity matrix (:mod:`oed.design.linear_model`), the
posterior covariance and the design criteria (:mod:`oed.design.information`) and the
IPOPT schedule optimisers with a convex-relaxation lower bound (:mod:`oed.design.local`,
:mod:`oed.design.relaxation`).  The shared scenario model lives in :mod:`oed.scenario`.

Python API:

* :func:`load_scenario` -- a built-in scenario by name or a TOML file;
* :func:`schedule` -- the measurement-schedule optimisation of ``thrust-oed schedule``
  (:func:`oed.design.schedule.schedule`; returns the content of ``result.json``).

Example::

    from oed import load_scenario, schedule

    result = schedule(load_scenario("single-segment"))    # ~15 s
    print(f"thrust sigma {result['sigma_uniform']['a1']:.3f} -> {result['sigma_optimized']['a1']:.3f} um/s^2")
    # thrust sigma 0.160 -> 0.126 um/s^2
"""

from oed.scenario import Scenario, ScenarioError, load_scenario

__all__ = ["Scenario", "ScenarioError", "load_scenario", "schedule", "__version__"]


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("thrust-oed")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree that is not installed
        return "unknown"


__version__ = _version()


def __getattr__(name: str):
    if name == "schedule":  # loaded on first use: the optimiser imports CasADi
        from oed.design.schedule import schedule

        return schedule
    raise AttributeError(f"module 'oed' has no attribute {name!r} (the API is load_scenario, schedule)")
