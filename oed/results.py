"""Machine-readable results: JSON with NumPy values, flat CSV tables, one output folder per
command.  Files are written atomically (a reader never sees half a file)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["plain", "to_jsonable", "write_json", "read_json", "write_csv", "output_dir"]


def plain(value: Any) -> str:
    """A value as an error message shows it: numbers (NumPy scalars too) in plain ``g``
    notation, arrays and sequences element by element, anything else by ``repr``, so a
    message never reads ``np.float64(2400.0)``.

    Args:
        value: what the user gave.

    Returns:
        Its text.

    Example:
        >>> plain(np.float64(2400.0)), plain(np.array([1.5, 2.0])), plain("ab")
        ('2400', '[1.5, 2]', "'ab'")
    """
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return f"{float(value):g}"
    if isinstance(value, (list, tuple, np.ndarray)):
        return "[" + ", ".join(plain(v) for v in (value.tolist() if isinstance(value, np.ndarray) else value)) + "]"
    return repr(value)


def to_jsonable(obj: Any) -> Any:
    """Convert NumPy scalars/arrays (and tuples, Paths) into plain JSON types; NaN and
    infinities become ``None`` so the file stays valid JSON.

    Args:
        obj: nested dicts, lists, tuples, arrays, scalars and paths.

    Returns:
        The same structure in plain Python types.
    """
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj


def write_json(path: str | Path, obj: Any) -> Path:
    """Write ``obj`` (through :func:`to_jsonable`) as indented JSON, atomically.

    Args:
        path: the file (its folder is created).
        obj: the data.

    Returns:
        The path written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(to_jsonable(obj), indent=2) + "\n")
    tmp.replace(path)  # atomic: a reader never sees half a file
    return path


def _csv_cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))  # shortest text that reads back to the same float
    text = str(value)
    if any(c in text for c in ',"\n'):
        raise ValueError(f"CSV cell: {text!r} holds a comma, quote or newline")
    return text


def write_csv(path: str | Path, header, rows) -> Path:
    r"""Write a table as CSV: one header line, one line per row.

    Args:
        path: output file (its folder is created).
        header: column names.
        rows: sequences of cells, as many as ``header``; ``None`` becomes an empty cell,
            floats their shortest round-trip text (``repr``), integers and strings as is.

    Returns:
        The path written.

    Example:
        >>> import tempfile, pathlib
        >>> p = write_csv(pathlib.Path(tempfile.mkdtemp()) / "t.csv", ["x", "y"], [[1, 0.1], [2, None]])
        >>> p.read_text()
        'x,y\n1,0.1\n2,\n'
    """
    header = [str(h) for h in header]
    lines = [",".join(_csv_cell(h) for h in header)]
    for i, row in enumerate(rows):
        row = list(row)
        if len(row) != len(header):
            raise ValueError(f"rows: row {i + 1} has {len(row)} cells, the header {len(header)}")
        lines.append(",".join(_csv_cell(v) for v in row))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(path)
    return path


def read_json(path: str | Path) -> Any:
    """The parsed JSON document at ``path``."""
    return json.loads(Path(path).read_text())


def output_dir(path: str | Path) -> Path:
    """The ``--out`` folder of a command, created if missing.

    Args:
        path: the folder.

    Returns:
        It as a ``Path``.

    Raises:
        ValueError: ``path`` exists and is not a folder.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ValueError(f"--out: {p} exists and is not a folder")
    p.mkdir(parents=True, exist_ok=True)
    return p
