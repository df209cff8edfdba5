"""Measurement-schedule design (seed 001): the linear model, the information, the criteria,
the IPOPT optimisers and the schedule command.

The package is callable: ``design(scenario, **options)`` (``from oed import design``) runs
:func:`oed.design.schedule.schedule`, the optimisation of ``thrust-oed schedule``.

Args:
    scenario: :class:`oed.scenario.Scenario` or a built-in name / TOML path.
    options: keywords of :func:`oed.design.schedule.schedule`:
        out: directory for ``result.json`` and the figures (default: write nothing).
        criterion: ``"variance"``, ``"A"`` or ``"D"`` (default the scenario's ``[design]``).
        parameters: names the criterion is taken over (default the scenario's).
        optimize: ``"measurements"``, ``"segments"`` or ``"both"`` (default the scenario's).
        seed: seed of the multistart points.
        multistart: number of starts (default the scenario's).
        figures: write the figures when ``out`` is given.

Returns:
    The result dictionary written as ``result.json``: ``measurement_times_s`` (s),
    ``segments_h`` (h), ``sigma_uniform`` / ``sigma_optimized`` per parameter (m, m/s,
    um/s^2), ``change_percent``, the ``criterion`` values, the relaxation ``lower_bound`` and
    ``gap``, the solver status.

Example:
    >>> from oed import design, load_scenario
    >>> result = design(load_scenario("single-segment"))                      # doctest: +SKIP
    >>> round(result["change_percent"]["a1"], 1)                               # doctest: +SKIP
    -20.9
"""

import sys
import types


class _CallableDesign(types.ModuleType):
    def __call__(self, scenario, **options) -> dict:
        """:func:`oed.design.schedule.schedule` (see the package docstring)."""
        from oed.design.schedule import schedule

        return schedule(scenario, **options)


sys.modules[__name__].__class__ = _CallableDesign
