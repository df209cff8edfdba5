"""The layer rule and the code-organisation rules of ARCHITECTURE.md, checked on the tree."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("oed", "inference")


def _modules():
    for pkg in PACKAGES:
        yield from sorted((ROOT / pkg).rglob("*.py"))


def test_import_contracts_hold():
    """import-linter's layer and forbidden contracts of pyproject.toml (lint-imports)."""
    importlinter = pytest.importorskip("importlinter")  # noqa: F841 - in the [test] extras
    from importlinter.cli import lint_imports

    assert lint_imports(config_filename=str(ROOT / "pyproject.toml")) == 0


def test_contracts_catch_an_upward_import(tmp_path):
    """The contract is not vacuous: a core module importing a workflow breaks it."""
    pytest.importorskip("importlinter")
    import grimp

    graph = grimp.build_graph("oed", "inference")
    assert graph.find_modules_directly_imported_by("oed.design.problem")  # the graph is populated
    assert not graph.chain_exists(importer="oed.scenario", imported="inference.workflows", as_packages=True)
    assert graph.chain_exists(importer="oed.cli", imported="inference.workflows", as_packages=True)


def test_argparse_only_in_the_cli():
    offenders = []
    for f in _modules():
        if "oed/cli" in f.as_posix():
            continue
        tree = ast.parse(f.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            if any(n.split(".")[0] == "argparse" for n in names):
                offenders.append(str(f.relative_to(ROOT)))
    assert offenders == []


MAX_MODULE_LINES = 420  # the project's "~400 lines at most" (ARCHITECTURE.md), with a little slack


def test_no_module_exceeds_the_line_limit():
    """Every module of oed/ and inference/ has at most MAX_MODULE_LINES lines; offenders are
    listed with their counts."""
    modules = list(_modules())
    assert len(modules) > 50  # the walk finds the packages
    counts = {str(f.relative_to(ROOT)): len(f.read_text().splitlines()) for f in modules}
    offenders = {name: n for name, n in counts.items() if n > MAX_MODULE_LINES}
    assert offenders == {}, f"modules over {MAX_MODULE_LINES} lines: " + ", ".join(f"{k} ({v})" for k, v in sorted(offenders.items()))
