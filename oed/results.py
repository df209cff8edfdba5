"""Machine-readable results: JSON with NumPy values, one output folder per command."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["to_jsonable", "write_json", "read_json", "output_dir"]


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
