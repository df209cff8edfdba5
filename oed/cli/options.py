"""Checks of command-line options, run by the handlers before any work: each failure is a
``ValueError`` whose message names the option and what was expected (``main`` prints it
and exits with status 2).  Only the standard library is imported,
so the checks cost nothing at start-up."""

from __future__ import annotations

import json
from pathlib import Path

__all__ = ["INFERENCE_METHODS", "METHOD_ALIASES", "ENSEMBLE_METHODS", "EXIT_CODES", "at_least", "existing_file",
           "int_list", "json_file", "method", "name_list", "positive"]

# the methods of inference.estimation.methods.METHODS and their aliases, spelled here so that
# building the parser imports nothing heavy (tests/cli/test_cli.py checks that they agree)
INFERENCE_METHODS = ("ensemble", "es-mda", "ies", "linearized", "batch")
METHOD_ALIASES = {"linearised": "linearized", "es_mda": "es-mda", "esmda": "es-mda", "enkf": "ensemble",
                  "sies": "ies", "iterative": "ies"}
ENSEMBLE_METHODS = ("ensemble", "es-mda", "ies")

EXIT_CODES = (
    (0, "success: the result passed its checks (a verdict consistent, conservative or over-confident)"),
    (1, "the computation ran but its result must not be quoted: a FAILED consistency verdict, an optimiser "
        "that did not converge, a verify ratio out of its band, failed Monte Carlo samples"),
    (2, "bad input, refused before the work or by the data gate: an option, the scenario, a measurement file, "
        "data that do not belong to the scenario's orbit or epoch, an ensemble below its size floor"),
    (3, "diagnose only: the gap between model and data stays open after every addition"),
    (4, "internal failure: a computation broke down (non-finite numbers, a singular matrix) on inputs that passed "
        "their checks; the message names the step that failed"),
)
"""The exit statuses of ``thrust-oed`` (the ``--help`` epilog prints this table; docs/reference/exit-status.md shows it)."""


def method(text: str) -> str:
    """``--method``: a name of :data:`INFERENCE_METHODS` or an alias of
    :data:`METHOD_ALIASES` (any case), returned as the method name (an argparse ``type``)."""
    key = str(text).strip().lower()
    return METHOD_ALIASES.get(key, key)


def at_least(value, option: str, low: int):
    """An integer option (``None`` passes: "use the default") that must be >= ``low``."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"{option}: expected an integer >= {low}, got {value!r}")
    return value


def positive(value, option: str):
    """A number option (``None`` passes) that must be > 0 and finite."""
    if value is None:
        return None
    if not (isinstance(value, (int, float)) and 0 < value < float("inf")):
        raise ValueError(f"{option}: expected a positive number, got {value!r}")
    return value


def existing_file(path, option: str) -> Path:
    """A file that must exist."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{option}: {p} is not an existing file")
    return p


def json_file(path, option: str):
    """The parsed content of a JSON file that must exist."""
    p = existing_file(path, option)
    try:
        return json.loads(p.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{option}: {p} is not a JSON file ({exc})") from None


def name_list(text, option: str) -> list[str] | None:
    """Comma-separated names (``None`` or empty: ``None``), e.g. ``--parameters a1,a2``."""
    if text is None:
        return None
    names = [x.strip() for x in str(text).split(",")]
    if not all(names):
        raise ValueError(f"{option}: expected comma-separated names, got {text!r}")
    return names


def int_list(text, option: str) -> list[int]:
    """Comma-separated integers, at least one (e.g. ``--bands 0,1,2,3``)."""
    try:
        vals = [int(x) for x in str(text).split(",") if x.strip() != ""]
    except ValueError:
        raise ValueError(f"{option}: expected comma-separated integers, got {text!r}") from None
    if not vals:
        raise ValueError(f"{option}: expected at least one integer, got {text!r}")
    return vals
