"""The command line: the parser imports nothing heavy, and every bad option is refused
before any work with a message naming the option (exit status 2)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from oed.cli import main

ROOT = Path(__file__).resolve().parents[2]


def test_parser_imports_nothing_heavy():
    code = ("import sys, oed.cli; oed.cli.build_parser(); "
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'casadi', 'scipy', 'matplotlib', 'brahe', "
            "'inference'}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True,
                         env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert out.stdout.strip() == "[]"


def test_method_choices_are_the_inference_methods():
    from inference.estimation.methods import METHODS
    from oed.cli.options import INFERENCE_METHODS

    assert INFERENCE_METHODS == METHODS


def _toml(tmp_path) -> Path:
    p = tmp_path / "s.toml"
    p.write_text("x = 1\n")
    return p


@pytest.mark.parametrize("argv, option", [
    (["diagnose", "single-segment", "{tmp}/missing.csv", "--out", "{tmp}/o"], "MEASUREMENTS"),
    (["diagnose", "single-segment", "{toml}", "--out", "{tmp}/o", "--alpha", "2"], "alpha"),
    (["diagnose", "single-segment", "{toml}", "--out", "{tmp}/o", "--max-steps", "-1"], "max_steps"),
    (["diagnose", "single-segment", "{toml}", "--out", "{tmp}/o", "--step", "0"], "--step"),
    (["diagnose", "single-segment", "{toml}", "--plan", "--out", "{tmp}/o"], "MEASUREMENTS"),
    (["diagnose", "single-segment", "{toml}", "--schedule", "{toml}", "--out", "{tmp}/o"], "--schedule"),
    (["diagnose", "single-segment", "--out", "{tmp}/o"], "MEASUREMENTS and --out"),
    (["verify", "single-segment", "--schedule", "{tmp}/missing.json", "--out", "{tmp}/o"], "--schedule"),
    (["verify", "single-segment", "--schedule", "{toml}", "--out", "{tmp}/o"], "--schedule"),
    (["verify", "single-segment", "--ensemble", "1", "--out", "{tmp}/o"], "--ensemble"),
    (["demo", "single-segment", "--ensemble", "1", "--out", "{tmp}/o"], "--ensemble"),
    (["montecarlo", "--workers", "0", "--out", "{tmp}/o"], "--workers"),
    (["montecarlo", "--samples", "0", "--out", "{tmp}/o"], "--samples"),
    (["montecarlo", "--executor", "ray", "--out", "{tmp}/o"], "--executor"),
    (["simulate", "single-segment", "--schedule", "{tmp}/missing.txt", "--out", "{tmp}/o"], "--schedule"),
    (["simulate", "single-segment", "--times", "{tmp}/missing.txt", "--out", "{tmp}/o"], "--times"),
    (["simulate", "single-segment", "--seed", "-1", "--out", "{tmp}/o"], "--seed"),
    (["calibrate", "single-segment", "--step", "0", "--out", "{tmp}/o"], "--step"),
    (["calibrate", "single-segment", "--bands", "0,x", "--out", "{tmp}/o"], "--bands"),
    (["calibrate", "single-segment", "--degree", "70", "--out", "{tmp}/o"], "--degree"),
    (["calibrate", "single-segment", "--kernel", "eq,eq", "--out", "{tmp}/o"], "--kernel"),
    (["schedule", "single-segment", "--multistart", "-1", "--out", "{tmp}/o"], "--multistart"),
    (["schedule", "single-segment", "--parameters", "a1,", "--out", "{tmp}/o"], "--parameters"),
    (["trade", "single-segment", "--vary", "measurements.count=20,40", "--parameters", "a9", "--out", "{tmp}/o"],
     "--parameters"),
    (["scenarios", "{toml}"], "NAME"),
])
def test_bad_option_is_refused_before_any_work(tmp_path, capsys, argv, option):
    toml = _toml(tmp_path)
    argv = [a.format(tmp=tmp_path, toml=toml) for a in argv]
    if argv[0] == "scenarios":  # a valid scenario file that is not a built-in name
        from oed.scenario import builtin_toml

        toml.write_text(builtin_toml("single-segment"))
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"error: {option}" in err or f"error: scenario error: {option}" in err, err
    assert not (tmp_path / "o").exists()


def test_unknown_method_is_refused_by_the_parser(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["montecarlo", "--method", "mcmc", "--out", "/tmp/never"])
    assert exc.value.code == 2
    assert "--method" in capsys.readouterr().err
