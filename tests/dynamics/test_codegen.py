"""The compile step announces itself on stderr, once per real build and never on a cache hit."""

from __future__ import annotations

import shutil

import pytest

from inference.dynamics import codegen


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs a C compiler")
def test_compiling_prints_one_line_only_when_it_compiles(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("THRUST_OED_CACHE", str(tmp_path))
    monkeypatch.setenv("CC", "gcc")
    src = "double thrust_oed_test_twice(double x) { return 2.0 * x; }\n"
    so, now = codegen.compile_source("thrust_oed_test", src, flags=("-O0", "-fPIC", "-shared"))
    err = capsys.readouterr().err
    assert now and so.exists()
    assert err.count("compiling the dynamics for this degree (one time, about ") == 1
    assert "compiled in" in err or "done in" in err
    again, now = codegen.compile_source("thrust_oed_test", src, flags=("-O0", "-fPIC", "-shared"))
    assert again == so and not now and capsys.readouterr().err == ""
