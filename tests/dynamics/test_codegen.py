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


_COUNTING = """
import json
from inference.dynamics import codegen, linearization, propagator, step, variational_library
calls = []
def counting(original):
    def wrapper(*args, **kwargs):
        calls.append(args)
        return original(*args, **kwargs)
    return wrapper
for module in (propagator, step, variational_library):
    module.rk_step_function = counting(module.rk_step_function)
from oed.scenario import load_scenario
"""


def _warm_runs(tmp_path, body: str) -> tuple[dict, dict]:
    """Two fresh processes on one fresh compile cache, each running ``body`` after every maker of the
    symbolic step (``rk_step_function``) is wrapped to count its calls; each prints one JSON line."""
    import json
    import os
    import subprocess
    import sys
    import textwrap

    env = {**os.environ, "THRUST_OED_CACHE": str(tmp_path), "CC": "gcc"}
    env.pop(codegen.COMPILE_ENV, None)
    script = _COUNTING + textwrap.dedent(body)

    def run():
        proc = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr
        return json.loads(proc.stdout.strip().splitlines()[-1])

    return run(), run()


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs a C compiler")
def test_a_second_process_loads_the_simd_library_by_its_inputs_without_building_the_step(tmp_path):
    """The warm path: a fresh process with the same inputs (sources, versions, flags, compiler)
    finds the SIMD library through the inputs index and never builds the symbolic step
    (``rk_step_function`` is not called); the first process built it once and recorded the entry.
    The same library and bit-identical positions either way.  Degree 2, a fresh cache."""
    first, second = _warm_runs(tmp_path, '''
        started = propagator.start_forward_compile(2)
        fm = propagator.ForwardModel(load_scenario("single-segment"), [0.0, 600.0, 1200.0], degree=2)
        pos = fm.propagate(fm.nominal_psi()[None])[0]
        traj = fm.trajectory(fm.nominal_psi())
        print(json.dumps({"calls": len(calls), "started": started, "compiles": len(codegen.COMPILES),
                          "library": fm.library_path.name, "positions": pos.tolist(), "states": traj.shape}))
    ''')
    assert first["calls"] >= 1 and first["started"] and first["compiles"] == 1
    assert [p.suffix for p in tmp_path.glob("thrust_oed_simd4_dop853_gauss2_2_*.inputs")] == [".inputs"]
    assert second["calls"] == 0 and not second["started"] and second["compiles"] == 0
    assert second["library"] == first["library"] and second["positions"] == first["positions"]
    assert second["states"] == first["states"]


def test_the_inputs_key_follows_every_input_of_the_generated_code(monkeypatch, tmp_path):
    """A changed dynamics source (here a stand-in for the source list), flag, name or extra setting
    changes the inputs key, so the index entry of the old inputs is not found and the next model
    builds the step the source-hash way; an entry whose library is gone is not found either."""
    from inference.dynamics import inputs_index

    monkeypatch.setenv("THRUST_OED_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("CC", "gcc")
    real = [p.relative_to(inputs_index._REPO_ROOT).as_posix() for p in inputs_index.input_sources()]
    for must in ("inference/dynamics/step.py", "inference/dynamics/forces.py", "inference/dynamics/simd.py",
                 "inference/dynamics/gravity.py", "oed/frames.py", "oed/constants.py", "oed/results.py"):
        assert must in real
    source = tmp_path / "dynamics_stand_in.py"
    source.write_text("GM = 3.986004415e14\n")
    monkeypatch.setattr(inputs_index, "input_sources", lambda: [source])
    key = inputs_index.input_key("thrust_oed_simd4_x", extra=("simd width 4",))
    assert key == inputs_index.input_key("thrust_oed_simd4_x", extra=("simd width 4",))
    assert key != inputs_index.input_key("thrust_oed_simd4_x", extra=("simd width 8",))
    assert key != inputs_index.input_key("thrust_oed_simd4_y", extra=("simd width 4",))
    assert key != inputs_index.input_key("thrust_oed_simd4_x", flags=("-O1", "-fPIC", "-shared"), extra=("simd width 4",))
    so = codegen.cache_dir() / "thrust_oed_simd4_x_0123456789abcdef0123.so"
    so.write_bytes(b"stand-in")
    inputs_index.record_inputs("thrust_oed_simd4_x", key, so)
    assert inputs_index.library_for_inputs("thrust_oed_simd4_x", key) == so
    source.write_text("GM = 3.986004418e14\n")  # an edited dynamics source
    changed = inputs_index.input_key("thrust_oed_simd4_x", extra=("simd width 4",))
    assert changed != key and inputs_index.library_for_inputs("thrust_oed_simd4_x", changed) is None
    so.unlink()
    assert inputs_index.library_for_inputs("thrust_oed_simd4_x", key) is None
    monkeypatch.setattr(inputs_index, "input_sources", lambda: [tmp_path / "missing.py"])
    assert inputs_index.input_key("thrust_oed_simd4_x") is None


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs a C compiler")
def test_a_second_process_loads_the_variational_library_by_its_inputs(tmp_path):
    """The linearisation's warm path: a fresh process finds the compiled variational step through
    the inputs index without building it symbolically (``rk_step_function`` is not called), and
    evaluates the same positions and Jacobian.  Degree 2, a fresh cache."""
    first, second = _warm_runs(tmp_path, '''
        sc = load_scenario("single-segment")
        started = linearization.start_linearization_compile(sc, degree=2)
        lin = linearization.Linearization(sc, [0.0, 600.0, 1200.0], degree=2)
        pos, J, _ = lin.evaluate(lin.nominal_psi())
        print(json.dumps({"calls": len(calls), "started": started, "compiles": len(codegen.COMPILES),
                          "library": lin.library_path.name, "positions": pos.tolist(), "J": J.tolist()}))
    ''')
    assert first["calls"] >= 1 and first["started"] and first["compiles"] == 1
    assert len(list(tmp_path.glob("thrust_oed_rk_dop853_gauss2_2_1_var_*.inputs"))) == 1
    assert second["calls"] == 0 and not second["started"] and second["compiles"] == 0
    assert second["library"] == first["library"]
    assert second["positions"] == first["positions"] and second["J"] == first["J"]
