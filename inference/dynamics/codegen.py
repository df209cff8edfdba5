"""Compile CasADi functions to a shared library once and cache it on disk.

The C source comes from ``casadi.CodeGenerator``; the library is built with the system C
compiler (``$CC`` or ``gcc``) and loaded with ``casadi.external``.  The cache key is the
SHA-256 of the generated source, the compiler command line, the compiler's version and
the CPU flags (``-march=native`` code must not run on another CPU), so a second run with
the same functions loads the library in milliseconds instead of rebuilding it.

**The inputs' key.**  A second key, on the inputs of the generated code rather than the code,
finds a library without building the CasADi function that generates it
(:mod:`inference.dynamics.inputs_index`; ``inputs=`` of :func:`compile_source` and
:func:`start_compile` records the entry).

Cache directory: ``$THRUST_OED_CACHE`` if set, else ``~/.cache/thrust-oed/casadi``.  It
must lie outside the source repository (compiled artefacts never go into the repo);
:func:`cache_dir` raises ``ValueError`` otherwise.

**Compiling announces itself**: a build (not a cache hit) prints one line to stderr,
"compiling the dynamics for this degree (one time, about 20 s for 1.0 MB of C) ...", with the
elapsed seconds (the estimate: :data:`SECONDS_PER_MB` of generated C)
ticking on a terminal and the time taken at the end.

**Once per process.**  A library is built at most once per process: a second request for the
same source (another arc, schedule or model object of the same degree) loads the cached
file, and a request while that source is being built (:func:`start_compile` runs the
compiler in a background thread, so a command can compile while it does other work) waits
for that build instead of starting another; processes sharing the cache (a Monte Carlo's
workers) take a lock per library, so one builds it and the others wait and load it.
:data:`COMPILES` records every build of the process (name, library, seconds).

**Without a compiler.**  ``THRUST_OED_COMPILE=0`` turns compilation off; when it is on
(default) but ``$CC`` (or ``gcc``) cannot build a shared library, :func:`compiler_ready`
logs one warning line and the models evaluate the same CasADi functions in CasADi's
virtual machine instead (same numbers, :data:`VM_SLOWDOWN` slower).
"""

from __future__ import annotations

import atexit
import hashlib
import logging
import os
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import Future
from functools import lru_cache
from pathlib import Path

import casadi as ca

from inference.dynamics.inputs_index import record_inputs as _record_inputs

__all__ = ["SECONDS_PER_MB", "COMPILES", "cache_dir", "compile_functions", "compile_source", "compiler_ready",
           "COMPILE_ENV", "DEFAULT_FLAGS", "VM_SLOWDOWN", "start_compile", "start_compile_functions",
           "wait_compiles"]

SECONDS_PER_MB = 20.0
"""Compile time per MB of generated C, s, on one core of this 2-core machine with the other core
busy: the degree-30 SIMD ensemble step (1.0 MB) in 13.7 s at ``-O3`` (13.5 s at ``-O1``, 15.1 s
at ``-O2``: the optimisation level hardly changes it), the scalar CasADi step (1.0 MB, ``-O3``) in
18 s, the variational step (2.15 MB, ``-O1``) in 55 s."""
COMPILES: list = []
"""Every build of this process, in order: ``{"name", "so_path", "seconds", "background"}`` (a test
hook: a command's builds are counted here; cache hits are not builds)."""

DEFAULT_FLAGS = ("-O3", "-march=native", "-fPIC", "-shared", "-fno-math-errno")
COMPILE_ENV = "THRUST_OED_COMPILE"
"""Environment switch: ``0``/``false``/``no``/``off`` = never compile (default on)."""
VM_SLOWDOWN = "4-25x"
"""Measured cost of CasADi's virtual machine against the compiled code, seed 000 example
at degree 30 over 16 h: the ensemble 23x (229 against 9.9 ms per member), the
linearisation 4x (0.56 against 0.14 s per evaluation)."""
_LOADED: dict = {}
_INFLIGHT: dict = {}  # library path -> Future of its build running in this process
_INFLIGHT_LOCK = threading.Lock()
_RUNNING: dict = {}  # compiler process -> its temporary output file
_REPO_ROOT = Path(__file__).resolve().parents[2]
_WARNED: set = set()
_log = logging.getLogger("thrust_oed")


def cache_dir() -> Path:
    """The compile cache directory (created if missing)."""
    env = os.environ.get("THRUST_OED_CACHE")
    path = Path(env).expanduser() if env else Path.home() / ".cache" / "thrust-oed" / "casadi"
    path = path.resolve()
    if path == _REPO_ROOT or _REPO_ROOT in path.parents:
        raise ValueError(
            f"THRUST_OED_CACHE: {path} lies inside the source repository {_REPO_ROOT}; "
            "compiled libraries must be cached outside it"
        )
    path.mkdir(parents=True, exist_ok=True)
    return path


@lru_cache(maxsize=None)
def _toolchain_id(cc: str) -> str:
    try:
        version = subprocess.run([cc, "--version"], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        raise RuntimeError(f"C compiler {cc!r} not usable: {exc}") from None
    flags = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("flags"):
                flags = line
                break
    except OSError:  # pragma: no cover - non-Linux
        pass
    return version + "\n" + flags


@lru_cache(maxsize=None)
def _compiler_problem(cc: str) -> str | None:
    """``None`` when ``cc`` builds a shared library from a one-line C file, else why not."""
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp, "probe.c")
        src.write_text("double thrust_oed_probe(double x) { return 2.0 * x; }\n")
        try:
            run = subprocess.run([cc, "-fPIC", "-shared", str(src), "-o", str(Path(tmp, "probe.so"))],
                                 capture_output=True, text=True)
        except OSError as exc:
            return f"C compiler {cc!r} not usable ({exc.strerror or exc})"
        so = Path(tmp, "probe.so")
        if run.returncode != 0 or not so.exists() or so.stat().st_size == 0:
            return f"C compiler {cc!r} cannot build a shared library (exit {run.returncode})"
    return None


def compiler_ready() -> bool:
    """Whether the models should compile their steps to C.

    False when ``$THRUST_OED_COMPILE`` is ``0``/``false``/``no``/``off`` (silently: asked
    for), or when the C compiler (``$CC``, default ``gcc``) cannot build a shared library:
    then one warning line (once per compiler and process) says that CasADi's virtual
    machine is used instead, :data:`VM_SLOWDOWN` slower.

    Raises:
        ValueError: ``$THRUST_OED_COMPILE`` holds something else.
    """
    flag = os.environ.get(COMPILE_ENV, "1").strip().lower()
    if flag in ("0", "false", "no", "off"):
        return False
    if flag not in ("", "1", "true", "yes", "on"):
        raise ValueError(f"{COMPILE_ENV}: expected 0 or 1 (false/true, no/yes, off/on), got {flag!r}")
    cc = os.environ.get("CC", "gcc")
    problem = _compiler_problem(cc)
    if problem is None:
        return True
    if cc not in _WARNED:
        _WARNED.add(cc)
        _log.warning(f"thrust-oed: {problem}; evaluating the dynamics in CasADi's virtual machine instead, "
                     f"{VM_SLOWDOWN} slower (set {COMPILE_ENV}=0 to choose this without the warning)")
    return False


def _function_source(name: str, functions) -> str:
    """The C source ``casadi.CodeGenerator`` writes for ``functions`` in one file."""
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator(f"{name}.c", {"with_header": False, "verbose": False})
        for f in functions:
            cg.add(f)
        cg.generate(tmp + os.sep)
        return Path(tmp, f"{name}.c").read_text()


def start_compile_functions(name: str, functions, flags=DEFAULT_FLAGS) -> Path | None:
    """:func:`start_compile` of the library :func:`compile_functions` builds for ``functions``."""
    return start_compile(name, _function_source(name, functions), flags)


def compile_functions(name: str, functions, flags=DEFAULT_FLAGS, verbose: bool = False):
    """Generate C for ``functions``, compile (or reuse the cached build) and load them.

    Args:
        name: library base name (a C identifier prefix).
        functions: list of ``casadi.Function`` to put in one library.
        flags: compiler flags (the cache key includes them).
        verbose: print when compiling.

    Returns:
        ``(externals, so_path, compiled_now)``: the loaded ``casadi.external`` functions
        in the order given, the library path, and whether this call ran the compiler.
    """
    if not name.isidentifier():
        raise ValueError(f"name: expected a C identifier, got {name!r}")
    if not functions:
        raise ValueError("functions: expected at least one casadi.Function")
    # in-process memo: the same Function objects (built once, lru-cached by their makers)
    # need neither code generation (~1 s at degree 30) nor a second load
    key = (name, tuple(id(f) for f in functions), tuple(flags))
    hit = _LOADED.get(key)
    if hit is not None and all(a is b for a, b in zip(hit[0], functions)):
        return list(hit[1]), hit[2], False
    so_path, compiled_now = compile_source(name, _function_source(name, functions), flags, verbose)
    externals = [ca.external(f.name(), str(so_path)) for f in functions]
    _LOADED[key] = (list(functions), externals, so_path)  # holding the functions keeps their ids unique
    return externals, so_path, compiled_now


def _library(name: str, source: str, flags) -> tuple[str, Path]:
    """The compiler and the cache path of the library built from ``source`` with ``flags``."""
    if not name.isidentifier():
        raise ValueError(f"name: expected a C identifier, got {name!r}")
    cc = os.environ.get("CC", "gcc")
    key = hashlib.sha256(
        "\n".join([source, cc, " ".join(flags), _toolchain_id(cc)]).encode()
    ).hexdigest()[:20]
    return cc, cache_dir() / f"{name}_{key}.so"


def _estimate_text(source: str, root: Path) -> str:
    mb = len(source) / 1e6
    return f"about {max(5.0, SECONDS_PER_MB * mb):.0f} s for {mb:.1f} MB of C; cached in {root}"


def _build(cc: str, name: str, source: str, flags, so_path: Path) -> float | None:
    """Run the compiler into a temporary file and move it to ``so_path``; returns the seconds,
    or ``None`` when another process built the library meanwhile (an exclusive lock on
    ``<library>.lock`` makes processes sharing the cache, e.g. a Monte Carlo's workers, build
    it once and the others wait and load it)."""
    import fcntl

    with open(so_path.with_suffix(".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        if so_path.exists():
            return None
        return _compile_now(cc, source, flags, so_path)


def _compile_now(cc: str, source: str, flags, so_path: Path) -> float:
    t0 = time.perf_counter()
    root = so_path.parent
    c_path = so_path.with_suffix(".c")
    c_path.write_text(source)
    fd, tmp_so = tempfile.mkstemp(suffix=".so", dir=root)
    os.close(fd)
    proc = subprocess.Popen([cc, *flags, str(c_path), "-o", tmp_so, "-lm"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    with _INFLIGHT_LOCK:
        _RUNNING[proc] = tmp_so
    try:
        _, stderr = proc.communicate()
    finally:
        with _INFLIGHT_LOCK:
            _RUNNING.pop(proc, None)
    if proc.returncode != 0:
        if os.path.exists(tmp_so):
            os.unlink(tmp_so)
        raise RuntimeError(f"compiling {c_path} failed (exit {proc.returncode}):\n{stderr[-4000:]}")
    os.replace(tmp_so, so_path)  # atomic: concurrent runs never load a partial file
    return time.perf_counter() - t0


def _stop_running() -> None:
    """At exit: a command that ends before its background build (a refusal, an error) stops the
    compiler and leaves no partial file in the cache."""
    with _INFLIGHT_LOCK:
        running = list(_RUNNING.items())
    for proc, tmp_so in running:
        proc.kill()
        proc.wait()
        if os.path.exists(tmp_so):
            os.unlink(tmp_so)


atexit.register(_stop_running)


def start_compile(name: str, source: str, flags=DEFAULT_FLAGS, inputs: str | None = None) -> Path | None:
    """Start building ``source`` in a background thread (the compiler is a separate process, so
    the caller's Python work and the compiler share the two cores); a later
    :func:`compile_source` of the same source waits for this build.

    Prints one line with the estimate when it starts.  Returns the library path, or ``None``
    when the library is cached already or being built in this process.  ``inputs``: the
    library's inputs key (:func:`inference.dynamics.inputs_index.input_key`), recorded in the index
    once the library exists.
    """
    cc, so_path = _library(name, source, flags)
    with _INFLIGHT_LOCK:
        cached = so_path.exists()
        if cached or so_path in _INFLIGHT:
            if cached:
                _record_inputs(name, inputs, so_path)
            return None
        fut: Future = Future()
        _INFLIGHT[so_path] = fut
    print(f"compiling the dynamics for this degree in the background (one time, "
          f"{_estimate_text(source, so_path.parent)}) ...", file=sys.stderr, flush=True)

    def run():
        try:
            _build_for(fut, cc, name, source, flags, so_path, background=True, inputs=inputs)
        except BaseException:  # noqa: S110 - already handed to whoever waits for the library
            pass

    threading.Thread(target=run, name=f"compile-{name}", daemon=True).start()
    return so_path


def compile_source(name: str, source: str, flags=DEFAULT_FLAGS, verbose: bool = False, inputs: str | None = None):
    """Compile C ``source`` to a shared library in the cache (or reuse the cached one, or wait for
    this process's build of it started by :func:`start_compile`).

    Args:
        name: library base name (a C identifier prefix).
        source: the C source text.
        flags: compiler flags (part of the cache key).
        verbose: print when compiling.
        inputs: the library's inputs key (:func:`inference.dynamics.inputs_index.input_key`),
            recorded in the index once the library exists.

    Returns:
        ``(so_path, compiled_now)``: ``compiled_now`` is whether this process built it.
    """
    cc, so_path = _library(name, source, flags)
    root = so_path.parent
    with _INFLIGHT_LOCK:
        fut = _INFLIGHT.get(so_path)
        if fut is None:
            if so_path.exists():
                _record_inputs(name, inputs, so_path)
                return so_path, False
            fut = Future()  # this thread builds it; any other waits for this build
            _INFLIGHT[so_path] = fut
            mine = True
        else:
            mine = False
    if not mine:
        t0 = time.perf_counter()
        if not fut.done():
            print("waiting for the background compile of the dynamics ...", file=sys.stderr, flush=True)
        seconds = fut.result()  # raises the build's error
        if seconds is not None and time.perf_counter() - t0 > 0.5:
            print(f"  compiled in {seconds:.1f} s (waited {time.perf_counter() - t0:.1f} s)", file=sys.stderr,
                  flush=True)
        _record_inputs(name, inputs, so_path)
        return so_path, seconds is not None
    note = f" ({so_path.with_suffix('.c').name})" if verbose else ""
    with _announce(f"compiling the dynamics for this degree (one time, {_estimate_text(source, root)}){note}"):
        seconds = _build_for(fut, cc, name, source, flags, so_path, background=False, inputs=inputs)
    return so_path, seconds is not None


def _build_for(fut, cc, name, source, flags, so_path, *, background: bool, inputs: str | None = None):
    """Build the library, record the compile in :data:`COMPILES` (and ``inputs`` in the index)
    and hand the outcome (its seconds, or its error, re-raised here) to everyone waiting on
    ``fut``."""
    try:
        seconds = _build(cc, name, source, flags, so_path)
    except BaseException as exc:
        fut.set_exception(exc)
        raise
    else:
        if seconds is not None:
            COMPILES.append({"name": name, "so_path": so_path, "seconds": seconds, "background": background})
        _record_inputs(name, inputs, so_path)
        fut.set_result(seconds)
        return seconds
    finally:
        with _INFLIGHT_LOCK:
            _INFLIGHT.pop(so_path, None)


def wait_compiles() -> None:
    """Wait for this process's background builds (:func:`start_compile`); raises a build's error.
    Called before work that other processes do (they would otherwise wait on the build's lock)."""
    with _INFLIGHT_LOCK:
        futures = list(_INFLIGHT.values())
    for fut in futures:
        fut.result()


class _announce:
    """One stderr line for a long step: the text, the elapsed seconds ticking every second on
    a terminal, and the time taken when it ends."""

    def __init__(self, text: str):
        self.text = text
        self._stop = threading.Event()

    def __enter__(self):
        self.t0 = time.perf_counter()
        self.tty = sys.stderr.isatty()
        print(f"{self.text} ...", end="" if self.tty else "\n", file=sys.stderr, flush=True)
        if self.tty:
            threading.Thread(target=self._tick, daemon=True).start()
        return self

    def _tick(self):
        while not self._stop.wait(1.0):
            print(f"\r{self.text} ... {time.perf_counter() - self.t0:.0f} s", end="", file=sys.stderr, flush=True)

    def __exit__(self, *exc):
        self._stop.set()
        took = f"{time.perf_counter() - self.t0:.1f} s"
        print(f"\r{self.text} ... done in {took}" if self.tty else f"  compiled in {took}", file=sys.stderr,
              flush=True)
        return False
