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


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs a C compiler")
def test_each_dynamics_function_compiles_once_per_process(monkeypatch, tmp_path, capsys):
    """What ``demo`` and ``verify`` build (forward models on two schedules of different length, the
    reference trajectory of each, a background build started first) compiles the ensemble step
    once; the CasADi backend on two grids compiles its step once too.  Degree 2, a fresh cache."""
    from inference.dynamics.propagator import ForwardModel, start_forward_compile
    from oed.scenario import load_scenario

    monkeypatch.setenv("THRUST_OED_CACHE", str(tmp_path))
    monkeypatch.setenv("CC", "gcc")
    monkeypatch.delenv(codegen.COMPILE_ENV, raising=False)
    sc = load_scenario("single-segment")
    uniform, optimised = [0.0, 600.0, 1200.0, 1800.0], [0.0, 300.0, 1500.0]
    before = len(codegen.COMPILES)
    assert start_forward_compile(2) is True
    assert start_forward_compile(2) is False  # under way: not a second build
    fms = [ForwardModel(sc, t, degree=2, compiled=True) for t in (uniform, optimised)]
    for fm in fms:
        psi = fm.nominal_psi()
        traj = fm.trajectory(psi)
        assert traj.shape == (fm.grid.n_steps + 1, 6)
        assert abs(traj[fm.grid.measurement_index, :3] - fm.propagate(psi[None])[0]).max() < 1e-9
    assert fms[0].library_path == fms[1].library_path
    built = codegen.COMPILES[before:]
    assert [b["name"] for b in built] == ["thrust_oed_simd4_dop853_gauss2_2"] and built[0]["background"]
    cas = [ForwardModel(sc, t, degree=2, compiled=True, backend="casadi") for t in (uniform, optimised)]
    for fm in cas:
        fm.trajectory(fm.nominal_psi())
    assert cas[0].library_path == cas[1].library_path
    assert [b["name"] for b in codegen.COMPILES[before + 1:]] == ["thrust_oed_rk_dop853_gauss2_2"]
    err = capsys.readouterr().err
    assert err.count("in the background (one time, about ") == 1
    assert err.count("compiling the dynamics for this degree") == 2
    assert start_forward_compile(2) is False  # cached now


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs a C compiler")
def test_processes_sharing_the_cache_build_a_library_once(monkeypatch, tmp_path):
    """Two processes (a Monte Carlo's workers) asking for the same library at once: one builds it,
    the other waits on its lock and loads it.  A slow compiler (a 1-s wrapper around gcc) makes the
    requests overlap."""
    import subprocess
    import sys
    import textwrap

    cc = tmp_path / "slow-cc"
    cc.write_text('#!/bin/sh\ncase "$1" in --version) exec gcc --version;; esac\nsleep 1\nexec gcc "$@"\n')
    cc.chmod(0o755)
    cache = tmp_path / "cache"
    env = {**__import__("os").environ, "THRUST_OED_CACHE": str(cache), "CC": str(cc)}
    script = textwrap.dedent('''
        from inference.dynamics import codegen
        so, now = codegen.compile_source("thrust_oed_lock", "double thrust_oed_lock(double x) { return x; }\\n",
                                         flags=("-O0", "-fPIC", "-shared"))
        print(int(now), so.name)
    ''')
    procs = [subprocess.Popen([sys.executable, "-c", script], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for _ in range(2)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    built = sorted(int(o.split()[0]) for o, _ in outs)
    assert built == [0, 1] and len({o.split()[1] for o, _ in outs}) == 1
    assert sorted(p.suffix for p in cache.iterdir() if p.suffix == ".so") == [".so"]  # no partial file left


def test_start_compiles_picks_the_libraries_of_the_methods(monkeypatch):
    """What each method starts: the SIMD step for the ensembles, the variational step (with every
    effect for diagnose) for the fits, and for a chained arc the SIMD step of its differenced
    Jacobian instead of a variational one; nothing twice, nothing for an unknown name."""
    from inference.dynamics import linearization, precompile, propagator
    from oed.scenario import load_scenario

    calls = []
    monkeypatch.setattr(propagator, "start_forward_compile", lambda degree: calls.append(("simd", degree)) or True)
    monkeypatch.setattr(linearization, "start_linearization_compile",
                        lambda sc, effects=(), degree=None: calls.append(("var", len(effects), degree)) or True)
    short, week = load_scenario("seed000-example"), load_scenario("campaign-7day")
    assert precompile.start_compiles(short, ["ensemble", "es-mda", "linearized", "diagnose", "other"]) == [
        "ensemble", "es-mda", "linearized", "diagnose"]
    assert calls[0] == ("simd", 30) and calls[2] == ("var", 0, 30) and calls[3][0] == "var" and calls[3][1] > 5
    calls.clear()
    assert precompile.start_compiles(week, ["linearized", "linearized", "diagnose"], degree=20) == ["linearized"]
    assert calls == [("simd", 20)]
