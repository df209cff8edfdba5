"""``thrust-oed``: one command line for designing, simulating, inferring and diagnosing.

Each package registers its sub-commands (``oed.cli.design_commands``, ``oed.cli.inference_commands``); heavy
imports happen only when a sub-command runs, so ``thrust-oed --help`` is instant.
"""

from __future__ import annotations

import argparse
import sys
import textwrap

from oed.scenario import ScenarioError


def _version() -> str:
    """The installed package's version (package metadata)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("thrust-oed")
    except PackageNotFoundError:  # pragma: no cover - run from a source tree that was never installed
        return "unknown (not installed: pip install -e .)"


def build_parser() -> argparse.ArgumentParser:
    from oed.cli import design_commands as oed_commands
    from oed.cli.options import EXIT_CODES

    parser = argparse.ArgumentParser(
        prog="thrust-oed",
        description="In-space thrust estimation for low-thrust propulsion: design the measurement and "
        "firing schedule, simulate GPS data, infer the thrust with an honest error bar.",
        epilog="exit status:\n" + "\n".join(textwrap.fill(text, 90, initial_indent=f"  {code}  ",
                                                            subsequent_indent="     ") for code, text in EXIT_CODES),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    oed_commands.register(sub)
    try:
        from oed.cli import inference_commands
    except ImportError as exc:  # pragma: no cover - only when the package is broken
        if getattr(exc, "name", None) not in ("oed.cli.inference_commands", "inference"):
            raise
    else:
        inference_commands.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except ScenarioError as exc:
        print(f"thrust-oed {args.command}: scenario error: {exc}", file=sys.stderr)
        return 2
    except (ValueError, FileNotFoundError, ArithmeticError) as exc:
        step = internal_failure_site(exc)
        if step is None:  # our own check refused an input
            print(f"thrust-oed {args.command}: error: {exc}", file=sys.stderr)
            return 2
        print(f"thrust-oed {args.command}: internal failure in {step}: {type(exc).__name__}: {exc}; the inputs passed "
              "their checks, so this is not a bad input: please report it with the scenario and the data",
              file=sys.stderr)
        return 4


def internal_failure_site(exc: BaseException) -> str | None:
    """Where an exception raised inside a library (NumPy, SciPy, CasADi), or an arithmetic error
    anywhere, left this package's code, as ``function (module file:line)``; None when this
    package raised it itself (a validator naming the input: bad input)."""
    import traceback

    frames = traceback.extract_tb(exc.__traceback__)
    ours = [f for f in frames if _is_ours(f.filename)]
    if not ours or (_is_ours(frames[-1].filename) and not isinstance(exc, ArithmeticError)):
        return None
    last = ours[-1]
    return f"{last.name} ({_short(last.filename)}:{last.lineno})"


def _package_roots() -> tuple:
    import importlib.util
    from pathlib import Path

    roots = []
    for name in ("oed", "inference"):
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.origin:
            roots.append(Path(spec.origin).resolve().parent)
    return tuple(roots)


def _is_ours(filename: str) -> bool:
    from pathlib import Path

    path = Path(filename).resolve()
    return any(root in path.parents for root in _package_roots())


def _short(filename: str) -> str:
    from pathlib import Path

    path = Path(filename).resolve()
    root = next(r for r in _package_roots() if r in path.parents)
    return str(path.relative_to(root.parent))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
