"""The inputs index of the compile cache: a library found by the inputs of its generated code.

The compile cache (:mod:`inference.dynamics.codegen`) keys a library on its generated C, and
hashing that C needs the CasADi function that generates it: building the degree-30 step
symbolically takes ~1.6 s, more than the rest of a warm start of the dynamics.  A library whose
source is a function of this package's own code can therefore also be found by a
second key on the *inputs* of its generator: the SHA-256 of the Python sources that build the
dynamics (:func:`input_sources`: every module of ``inference/dynamics/``, ``oed/constants.py``,
``oed/frames.py``, ``oed/results.py``), the casadi, brahe, numpy and scipy versions, the
library name, its extra settings (the SIMD width), the flags, the compiler and its toolchain
id.  A small index file ``<name>_<inputs key>.inputs`` in the cache directory names the library
built from those inputs (whose own name keeps the source hash); :func:`library_for_inputs`
reads it, so a warm run loads the library without building the step.  An index entry is
written when a library is built or found by its source with ``inputs=`` given; a changed
source, version, flag or compiler changes the key, and the next run goes the source-hash way
(building the step, reusing or building the library) and records the new entry.

Only a caller that builds its CasADi function from these sources alone (with no argument the
name and ``extra`` do not hold) may pass ``inputs=``: :func:`inference.dynamics.simd.simd_library`
does for the SIMD ensemble step; a function given by the caller goes the source-hash way only.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from functools import lru_cache
from pathlib import Path

__all__ = ["input_key", "input_sources", "library_for_inputs", "record_inputs"]

_REPO_ROOT = Path(__file__).resolve().parents[2]


def input_sources() -> list[Path]:
    """The Python sources whose code generates the dynamics libraries (part of :func:`input_key`):
    every module of ``inference/dynamics/``, ``oed/constants.py``, ``oed/frames.py`` and
    ``oed/results.py``."""
    return sorted((_REPO_ROOT / "inference" / "dynamics").glob("*.py")) + [
        _REPO_ROOT / "oed" / n for n in ("constants.py", "frames.py", "results.py")]


_INPUT_PACKAGES = ("casadi", "brahe", "numpy", "scipy")


@lru_cache(maxsize=None)
def _package_version(name: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(name)
    except PackageNotFoundError:  # pragma: no cover - a dependency
        return "absent"


def input_key(name: str, flags=None, extra=()) -> str | None:
    """The key of a library on the inputs of its generated code (module docstring): the sources
    of :func:`input_sources` (path and content), the versions of casadi, brahe, numpy and scipy,
    ``name``, ``extra`` (settings of the generator the name does not hold), ``flags`` (default
    :data:`inference.dynamics.codegen.DEFAULT_FLAGS`), the compiler and its toolchain id.
    ``None`` when a source cannot be read or the compiler does not answer (no fast path)."""
    from inference.dynamics.codegen import DEFAULT_FLAGS, _toolchain_id

    flags = DEFAULT_FLAGS if flags is None else flags
    cc = os.environ.get("CC", "gcc")
    h = hashlib.sha256()
    try:
        for path in input_sources():
            data = Path(path).read_bytes()
            where = Path(path).resolve()
            where = where.relative_to(_REPO_ROOT) if _REPO_ROOT in where.parents else where
            h.update(f"{where.as_posix()}\0{len(data)}\0".encode())
            h.update(data)
    except OSError:
        return None
    try:
        toolchain = _toolchain_id(cc)
    except RuntimeError:
        return None
    parts = [name, *(str(e) for e in extra), " ".join(flags), cc, toolchain,
             *(f"{p}=={_package_version(p)}" for p in _INPUT_PACKAGES)]
    h.update("\0".join(parts).encode())
    return h.hexdigest()[:20]


def _index_path(name: str, inputs: str, root: Path) -> Path:
    return root / f"{name}_{inputs}.inputs"


def library_for_inputs(name: str, inputs: str | None) -> Path | None:
    """The cached library recorded for the inputs key ``inputs`` (:func:`input_key`), or ``None``
    (no entry, or its library is gone)."""
    from inference.dynamics.codegen import cache_dir

    if inputs is None:
        return None
    root = cache_dir()
    try:
        lib = _index_path(name, inputs, root).read_text().strip()
    except OSError:
        return None
    so_path = root / lib
    if not lib.endswith(".so") or Path(lib).name != lib or not so_path.exists():
        return None
    return so_path


def record_inputs(name: str, inputs: str | None, so_path: Path) -> None:
    """Write the index entry ``inputs -> so_path`` (atomically; a cache that cannot be written
    only loses the fast path)."""
    if inputs is None or not so_path.exists():
        return
    index = _index_path(name, inputs, so_path.parent)
    try:
        if index.exists() and index.read_text().strip() == so_path.name:
            return
        fd, tmp = tempfile.mkstemp(suffix=".inputs.tmp", dir=so_path.parent)
        with os.fdopen(fd, "w") as fh:
            fh.write(so_path.name + "\n")
        os.replace(tmp, index)
    except OSError:  # pragma: no cover - read-only cache
        pass
