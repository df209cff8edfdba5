"""Find the missing effect (``thrust-oed diagnose``): one package, one module per piece.

* :mod:`~inference.workflows.diagnose.workflow`: the loop (fit, gap, screen, confirm, add,
  repeat) and its settings; its public names are re-exported here, so
  ``from inference.workflows.diagnose import diagnose`` works;
* :mod:`~inference.workflows.diagnose.fit`, :mod:`~inference.workflows.diagnose.statistics`,
  :mod:`~inference.workflows.diagnose.power`, :mod:`~inference.workflows.diagnose.screening`,
  :mod:`~inference.workflows.diagnose.confirmation`,
  :mod:`~inference.workflows.diagnose.ambiguity`: the pieces the loop calls;
* :mod:`~inference.workflows.diagnose.report`: diagnosis.json, report.md, the tables and figures;
* :mod:`~inference.workflows.diagnose.plan`: the detectability without data (``--plan``);
* :mod:`~inference.workflows.diagnose.matrix`: the test matrix (``studies/diagnose_matrix.py``).

The layering (an import-linter contract in ``pyproject.toml``): ``matrix`` -> ``plan`` ->
``workflow`` -> ``confirmation | screening | ambiguity | report`` -> ``power | fit`` ->
``statistics``; a module imports only modules below it.
"""

from inference.workflows.diagnose.workflow import (
    GAP_NOT_CLOSED_EXIT,
    MIN_MEASUREMENTS,
    Diagnosis,
    DiagnosisSettings,
    addition_cost,
    default_candidates,
    diagnose,
    group_moves_thrust_alike,
    thrust_summary,
)

__all__ = [
    "GAP_NOT_CLOSED_EXIT",
    "MIN_MEASUREMENTS",
    "Diagnosis",
    "DiagnosisSettings",
    "addition_cost",
    "default_candidates",
    "diagnose",
    "group_moves_thrust_alike",
    "thrust_summary",
]
