"""``thrust-oed``: one command line for designing, simulating, inferring and diagnosing.

Each package registers its sub-commands (``oed.cli.design_commands``, ``oed.cli.inference_commands``); heavy
imports happen only when a sub-command runs, so ``thrust-oed --help`` is instant.
"""

from __future__ import annotations

import argparse
import sys

from oed.scenario import ScenarioError


def build_parser() -> argparse.ArgumentParser:
    from oed.cli import design_commands as oed_commands

    parser = argparse.ArgumentParser(
        prog="thrust-oed",
        description="In-space thrust estimation for low-thrust propulsion: design the measurement and "
        "firing schedule, simulate GPS data, infer the thrust with an honest error bar.",
    )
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
    except (ValueError, FileNotFoundError) as exc:
        print(f"thrust-oed {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
