"""The scenario: one validated description of an orbit, a spacecraft, a maneuver, a
measurement plan and a prior, shared by every ``thrust-oed`` command.

A scenario is written once as TOML (docs/reference/scenario.md lists every key) or picked by name from
the built-ins (``single-segment``, ``three-segment``, ``three-segment-a2``,
``seed000-example``) and loaded into the frozen :class:`Scenario` dataclass with
:func:`load_scenario`.  Every bad input raises :class:`ScenarioError` naming the key and what
was expected.

Modules: :mod:`~oed.scenario.model` (the dataclasses), :mod:`~oed.scenario.parse` (TOML dict
-> Scenario, the key validation), :mod:`~oed.scenario.values` (its value validators),
:mod:`~oed.scenario.load` (files and built-ins, a document with a fitted kernel written in).
"""

from oed.scenario.load import (
    BUILTIN_SCENARIOS,
    builtin_toml,
    document_with_kernel,
    load_scenario,
)
from oed.scenario.model import (
    CRITERIA,
    DESIGN_MODELS,
    GP_KEYS,
    KERNEL_MODES,
    OPTIMIZE,
    OUTLIER_ACTIONS,
    Design,
    InferenceSettings,
    Maneuver,
    MeasurementPlan,
    Orbit,
    Prior,
    Scenario,
    ScenarioError,
    Spacecraft,
    TruthSettings,
)
from oed.scenario.parse import scenario_from_dict

__all__ = [
    "ScenarioError",
    "CRITERIA",
    "DESIGN_MODELS",
    "GP_KEYS",
    "KERNEL_MODES",
    "OUTLIER_ACTIONS",
    "OPTIMIZE",
    "Orbit",
    "Spacecraft",
    "Maneuver",
    "MeasurementPlan",
    "Prior",
    "Design",
    "InferenceSettings",
    "TruthSettings",
    "Scenario",
    "load_scenario",
    "scenario_from_dict",
    "document_with_kernel",
    "builtin_toml",
    "BUILTIN_SCENARIOS",
]
