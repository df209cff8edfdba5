"""The docstring examples of the public modules run (python -m doctest), so the
documentation cannot drift from the code; examples that need brahe truth or minutes of
compute are marked ``+SKIP`` in their modules."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "oed.parameters", "oed.measurements", "oed.results", "oed.scenario.load", "oed.scenario.keys", "oed.design.linear_model",
    "inference.dynamics.ephemerides", "inference.dynamics.gravity", "inference.dynamics.grid",
    "inference.dynamics.linearization", "inference.dynamics.propagator", "inference.dynamics.accumulate",
    "inference.information.chained_information",
    "inference.noise.kernels", "inference.noise.sampling", "inference.noise.step_noise",
    "inference.estimation.enkf", "inference.estimation.posterior", "inference.estimation.continuation", "inference.estimation.methods", "inference.estimation.verdicts", "oed.scenario.model",
    "inference.workflows.headline", "inference.workflows.inflight", "inference.estimation.sequential",
    "inference.workflows.calibrate", "inference.workflows.diagnose.workflow", "inference.workflows.diagnose.statistics",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name):
    failed, attempted = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert attempted > 0, f"{name}: no docstring example"
    assert failed == 0, f"{name}: {failed} of {attempted} docstring examples failed"
