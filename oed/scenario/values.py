"""Value validators of the scenario parser (:mod:`oed.scenario.parse`): numbers, integers,
``[start, end]`` interval lists, table keys (with a "did you mean" hint) and sub-tables.
Each raises :class:`~oed.scenario.model.ScenarioError` naming the key and what was expected.
"""

from __future__ import annotations

import difflib
import math
from pathlib import Path
from typing import Any

import numpy as np

from oed.results import plain
from oed.scenario.model import ScenarioError

__all__ = ["number", "integer", "number_list", "interval_list", "check_keys", "get_table"]


def number(value: Any, key: str, *, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ScenarioError(f"{key}: expected a number, got {plain(value)}")
    v = float(value)
    if not math.isfinite(v):
        raise ScenarioError(f"{key}: expected a finite number, got {plain(value)}")
    if positive and v <= 0:
        raise ScenarioError(f"{key}: expected a positive number, got {plain(value)}")
    if nonneg and v < 0:
        raise ScenarioError(f"{key}: expected a non-negative number, got {plain(value)}")
    return v


def integer(value: Any, key: str, *, minimum: int | None = None) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ScenarioError(f"{key}: expected an integer, got {plain(value)}")
    if minimum is not None and value < minimum:
        raise ScenarioError(f"{key}: expected an integer >= {minimum}, got {plain(value)}")
    return int(value)


def number_list(value: Any, key: str, n: int, what: str) -> tuple[float, ...]:
    """``n`` finite numbers (a bare number counts as a list of one), each checked by
    :func:`number` under ``key[i]``; ``what`` names one element in the length message."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [value]
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ScenarioError(f"{key}: expected one {what} per segment ({n}), got {value!r}")
    return tuple(number(x, f"{key}[{i}]") for i, x in enumerate(value))


def interval_list(value: Any, key: str) -> tuple[tuple[float, float], ...]:
    if not isinstance(value, (list, tuple)):
        raise ScenarioError(f"{key}: expected a list of [start, end] pairs, got {value!r}")
    out = []
    for i, pair in enumerate(value):
        if not isinstance(pair, (list, tuple)) or len(pair) != 2:
            raise ScenarioError(f"{key}[{i}]: expected a [start, end] pair, got {pair!r}")
        a = number(pair[0], f"{key}[{i}][0]")
        b = number(pair[1], f"{key}[{i}][1]")
        if not b > a:
            raise ScenarioError(f"{key}[{i}]: end must be after start, got [{a}, {b}]")
        out.append((a, b))
    return tuple(out)


def check_keys(table: dict, allowed: set[str], where: str) -> None:
    for key in table:
        if key not in allowed:
            close = difflib.get_close_matches(key, sorted(allowed), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise ScenarioError(
                f"unknown key '{where}{key}'{hint} (allowed in [{where.rstrip('.') or 'top level'}]: "
                f"{', '.join(sorted(allowed))})"
            )


def get_table(data: dict, name: str, *, required: bool) -> dict:
    if name not in data:
        if required:
            raise ScenarioError(f"missing table [{name}]")
        return {}
    t = data[name]
    if not isinstance(t, dict):
        raise ScenarioError(f"[{name}]: expected a table, got {t!r}")
    return t


def resolve_file(path: str, source: str) -> str:
    """``path`` as given if absolute, else relative to the folder of the scenario file ``source``
    (the working directory when the scenario is not from a file)."""
    p = Path(path).expanduser()
    if p.is_absolute():
        return str(p)
    src = Path(source)
    base = src.parent if src.suffix == ".toml" and src.exists() else Path.cwd()
    return str((base / p).resolve())
