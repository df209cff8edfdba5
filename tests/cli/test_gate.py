"""Issue 15: no wrong answer with exit status 0.  One test per mistake of the issue's table
(a clear error with exit status 2, or a FAILED verdict with exit status 1), the headline
in um/s^2 and mN, the aliases, ``--version`` and the exit-status table."""

from __future__ import annotations

import json
import re
from importlib.metadata import version

import numpy as np
import pytest
import tomli_w

from oed.cli import main
from oed.measurements import write_measurements_csv


@pytest.fixture(scope="module")
def arc_files(simulated_arc, tmp_path_factory):
    """The short brahe arc as a scenario TOML and its measurements CSV."""
    sc, truth = simulated_arc
    d = tmp_path_factory.mktemp("arc")
    toml = d / "arc.toml"
    toml.write_text(tomli_w.dumps(sc.raw))
    csv = write_measurements_csv(d / "m.csv", truth.times_s, truth.measured_positions_m)
    return sc, truth, toml, csv, d


def _run(capsys, argv) -> tuple[int, str, str]:
    rc = main([str(a) for a in argv])
    out = capsys.readouterr()
    return rc, out.out, out.err


# --------------------------------------------------------------------------------------
# the table of issue 15, row by row
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("command", [["infer", "--method", "ensemble"], ["infer", "--method", "linearized"],
                                     ["diagnose"]])
def test_minutes_for_seconds_is_refused_naming_the_cause(arc_files, tmp_path, capsys, command):
    _, truth, toml, _, _ = arc_files
    csv = write_measurements_csv(tmp_path / "minutes.csv", truth.times_s / 60.0, truth.measured_positions_m)
    rc, _, err = _run(capsys, [command[0], toml, csv, *command[1:], "--out", tmp_path / "o"])
    assert rc == 2 and "minutes.csv" in err and "the times look like minutes, not seconds" in err, err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("members", [5, 20, 50])
def test_small_ensemble_is_refused_unless_forced(arc_files, tmp_path, capsys, members):
    _, _, toml, csv, _ = arc_files   # 19 fixes: floor max(57 + 3, 10 * 8) = 80
    rc, _, err = _run(capsys, ["infer", toml, csv, "--ensemble", members, "--out", tmp_path / "o"])
    assert rc == 2 and f"--ensemble: {members} members are below the floor of 80" in err and "--force" in err
    assert not (tmp_path / "o").exists()


def test_epoch_two_hours_off_is_a_failed_fit(arc_files, tmp_path, capsys):
    sc, _, _, csv, _ = arc_files
    raw = json.loads(json.dumps(sc.raw))
    raw["orbit"]["epoch"] = "2022-01-01T02:00:00Z"
    toml = tmp_path / "late.toml"
    toml.write_text(tomli_w.dumps(raw))
    rc, out, _ = _run(capsys, ["infer", toml, csv, "--method", "linearized", "--out", tmp_path / "o"])
    assert rc == 1 and "FAILED: fit chi^2" in out and "orbit.epoch is not the data's epoch" in out
    assert "do not quote" in out and not re.search(r"a1 = [0-9.]+ \+/-", out)   # no sigma outside the warning
    doc = json.loads((tmp_path / "o" / "posterior.json").read_text())
    assert doc["verdict"]["level"] == "FAILED" and doc["verdict"]["direction"] == "over-confident"


@pytest.fixture(scope="module")
def seed000_files(seed000, tmp_path_factory):
    """seed000-example simulated once (16 h, 97 fixes, truth seed 1)."""
    from inference.truth.simulate import simulate_truth

    truth = simulate_truth(seed000)
    d = tmp_path_factory.mktemp("seed000")
    return write_measurements_csv(d / "m.csv", truth.times_s, truth.measured_positions_m)


def test_batch_on_the_seed000_example_fails_and_says_why(seed000_files, tmp_path, capsys):
    rc, out, _ = _run(capsys, ["infer", "seed000-example", seed000_files, "--method", "batch", "--out", tmp_path / "o"])
    assert rc == 1 and "FAILED: fit chi^2" in out and "far above" in out
    assert "batch least squares leaves the modelling error out" in out and "--method linearized" in out
    chi = json.loads((tmp_path / "o" / "posterior.json").read_text())["fit"]["chi2_per_dof"]
    assert chi > 10   # 14.6 in docs/reference/methods.md


def test_altitude_in_metres_is_refused(tmp_path, capsys):
    from oed.scenario import builtin_toml

    toml = tmp_path / "alt.toml"
    toml.write_text(builtin_toml("single-segment").replace("altitude_km = 425.0", "altitude_km = 425000"))
    rc, _, err = _run(capsys, ["schedule", toml, "--out", tmp_path / "o"])
    assert rc == 2 and "orbit.altitude_km" in err and "425000 m = 425 km" in err
    assert not (tmp_path / "o").exists()


def test_british_method_names_are_aliases(tmp_path, capsys):
    from inference.estimation.methods import METHOD_ALIASES, METHODS, method_name
    from oed.cli import build_parser
    from oed.cli.options import INFERENCE_METHODS
    from oed.cli.options import METHOD_ALIASES as CLI_ALIASES

    assert CLI_ALIASES == METHOD_ALIASES and INFERENCE_METHODS == METHODS
    args = build_parser().parse_args(["montecarlo", "--method", "linearised", "--out", str(tmp_path / "o")])
    assert args.method == "linearized" and method_name("Linearised") == "linearized"
    # the manual's spelling with an ensemble size: refused before any sample is simulated
    rc, _, err = _run(capsys, ["montecarlo", "--method", "linearised", "--ensemble", "300", "--samples", "2",
                               "--out", tmp_path / "o"])
    assert rc == 2 and "--ensemble: only for the ensemble methods" in err and not (tmp_path / "o").exists()
    with pytest.raises(ValueError, match=r"method: expected one of ensemble, es-mda, ies, linearized, batch \(or "):
        method_name("mcmc")


@pytest.mark.parametrize("command", [["montecarlo"], ["verify", "single-segment", "--model", "full"]])
def test_unreachable_dask_scheduler_is_refused_before_any_work(tmp_path, capsys, command):
    import time

    t0 = time.perf_counter()
    rc, _, err = _run(capsys, [*command, "--executor", "dask=tcp://127.0.0.1:1", "--out", tmp_path / "o"])
    assert rc == 2 and "no Dask scheduler answers at 127.0.0.1:1" in err and time.perf_counter() - t0 < 10
    assert not (tmp_path / "o").exists()


def test_duplicate_and_offset_times_print_plain_numbers(arc_files, tmp_path, capsys):
    _, truth, toml, _, _ = arc_files
    t, r = truth.times_s.copy(), truth.measured_positions_m
    t[5] = t[4]
    dup = write_measurements_csv(tmp_path / "dup.csv", t, r)
    rc, _, err = _run(capsys, ["infer", toml, dup, "--out", tmp_path / "o"])
    assert rc == 2 and f"duplicate time: {t[5]:g} s after {t[4]:g} s" in err and "np." not in err
    off = write_measurements_csv(tmp_path / "off.csv", truth.times_s[:-5] + 2400.0, r[:-5])
    rc, _, err = _run(capsys, ["infer", toml, off, "--method", "linearized", "--out", tmp_path / "o"])
    assert rc == 2 and "an epoch offset" in err and "np." not in err
    assert not (tmp_path / "o").exists()


# --------------------------------------------------------------------------------------
# the headline, the figures' truth, --version and the exit-status table
# --------------------------------------------------------------------------------------


def test_infer_headline_gives_thrust_in_mN_with_sigma_and_the_prior(arc_files, tmp_path, capsys):
    sc, _, toml, csv, _ = arc_files
    rc, out, _ = _run(capsys, ["infer", toml, csv, "--method", "linearized", "--out", tmp_path / "o"])
    assert rc == 0
    doc = json.loads((tmp_path / "o" / "posterior.json").read_text())
    a, sa = doc["estimates"]["a1"]["mean"], doc["estimates"]["a1"]["sigma"]
    m = sc.spacecraft.mass_kg
    assert doc["thrust_mN"]["a1"]["value"] == pytest.approx(m * a * 1e-3, rel=1e-12)
    assert doc["thrust_mN"]["a1"]["sigma"] == pytest.approx(m * sa * 1e-3, rel=1e-12)
    got = re.search(r"thrust a1 = ([0-9.]+) \+/- ([0-9.]+) um/s\^2 = ([0-9.]+) \+/- ([0-9.]+) mN", out)
    assert got, out
    half = 0.51 * 10.0 ** -len(got.group(4).split(".")[1])   # half the last printed digit
    assert float(got.group(3)) == pytest.approx(m * a * 1e-3, abs=half)
    assert float(got.group(4)) == pytest.approx(m * sa * 1e-3, abs=half)
    assert f"verdict: {doc['verdict']['level']}" in out and "prior: [inference] (seed 000 Section 6)" in out
    assert doc["prior"]["same_as_design"] is True and doc["ensemble_size"] is None


def test_diagnose_headline_and_verify_headline(arc_files, tmp_path, capsys, make_scenario):
    from inference.workflows.headline import verify_headline

    sc, _, toml, csv, _ = arc_files
    rc, out, _ = _run(capsys, ["diagnose", toml, csv, "--max-steps", "0", "--out", tmp_path / "o"])
    doc = json.loads((tmp_path / "o" / "diagnosis.json").read_text())
    a, sa = doc["final_parameters"]["a1"]["value"], doc["final_parameters"]["a1"]["sigma"]
    got = re.search(r"thrust a1 = ([0-9.]+) \+/- ([0-9.]+) um/s\^2 = ([0-9.]+) \+/- ([0-9.]+) mN", out)
    assert rc == 0 and got and float(got.group(3)) == pytest.approx(sc.spacecraft.mass_kg * a * 1e-3, rel=1e-3)
    assert float(got.group(2)) == pytest.approx(sa, rel=5e-3) and "verdict: " in out
    # verify / demo: one headline per schedule from the verify result
    res = {"rows": {"a1": {"mean_numerical_uniform": 24.7, "sigma_numerical_uniform": 0.155,
                           "mean_numerical_optimized": 24.8, "sigma_numerical_optimized": 0.123}},
           "verdict": {"uniform": {"level": "consistent", "message": "NIS 81 inside"},
                       "optimized": {"level": "FAILED", "message": "NIS far above"}}, "prior": "[prior]"}
    lines = verify_headline(make_scenario("single-segment"), res)
    assert "thrust a1 = 24.700 +/- 0.155 um/s^2 = 0.098800 +/- 0.000620 mN (m = 4 kg)" in lines[1]
    assert lines[4] == "inferred, optimised schedule:" and lines[5] == "  FAILED: NIS far above"


def test_truth_line_only_from_a_truth_file(monkeypatch):
    from inference.workflows import plots

    class Post:  # the attributes plot_marginals reads
        parameters = ["drag", "a1"]
        ensemble = np.random.default_rng(0).normal([2.0, 25.0], [0.2, 0.3], size=(400, 2))
        scenario_name, method, ensemble_size = "s", "ensemble", 400

    seen = []
    monkeypatch.setattr(plots, "save_figure", lambda fig, path: seen.append(fig))
    plots.plot_marginals(Post(), "x.png", None)
    plots.plot_marginals(Post(), "x.png", {"a1": 25.0})
    labels = [[ln.get_label() for ax in f.axes for ln in ax.lines] for f in seen]
    assert plots.TRUTH_LABEL not in labels[0] and labels[1].count(plots.TRUTH_LABEL) == 1


def test_residual_figure_draws_the_predicted_band(monkeypatch):
    from inference.workflows import plots

    seen = []
    monkeypatch.setattr(plots, "save_figure", lambda fig, path: seen.append(fig))
    t = np.arange(10) * 600.0
    plots.plot_residuals(t, np.ones((10, 3)), "x.png", 3.3, [[0.0, 1800.0]], "t", np.full((10, 3), 50.0))
    fig = seen[0]
    assert [ax.get_ylabel() for ax in fig.axes] == ["radial [m]", "along-track [m]", "cross-track [m]"]
    labels = {h.get_label() for ax in fig.axes for h in ax.collections + ax.patches}
    assert "predicted 1-sigma: noise + modelling error" in labels and "GPS noise 1-sigma (3.3 m)" in labels
    assert "100 % inside 1-sigma" in fig.axes[0].get_title(loc="left")


def test_version_and_exit_status_table(capsys):
    from oed.cli.options import EXIT_CODES

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.strip() == f"thrust-oed {version('thrust-oed')}"
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    assert "exit status:" in text and [c for c, _ in EXIT_CODES] == [0, 1, 2, 3, 4]
    manual = (__import__("pathlib").Path(__file__).resolve().parents[2] / "docs" / "reference"
              / "exit-status.md").read_text()
    for code, what in EXIT_CODES:
        assert f"| {code} | {what} |" in manual


def test_infer_defaults_to_the_linearised_fit_with_the_empirical_covariance(arc_files, tmp_path, capsys):
    """With the empirical modelling-error covariance (the default of new scenarios) an infer
    without --method fits by Gauss-Newton and says why; with a kernel it stays seed 000's
    ensemble; an ensemble option names the ensemble."""
    from conftest import synthetic_error_arcs
    from inference.estimation.methods import default_method
    from oed.scenario import load_scenario, scenario_from_dict

    sc, _, toml, csv, d = arc_files
    raw = {**sc.raw, "inference": {**sc.raw.get("inference", {}), "error_series": "arcs.npz"}}
    synthetic_error_arcs(5).save(tmp_path / "arcs.npz")
    emp = tmp_path / "emp.toml"
    emp.write_text(tomli_w.dumps(raw))
    assert default_method(load_scenario(emp))[0] == "linearized" and default_method(sc)[0] == "ensemble"
    assert default_method(load_scenario("seed000-example"))[0] == "ensemble"  # the seeds' reproductions
    unresolved = scenario_from_dict({**sc.raw, "inference": {"kernel": "empirical"}})
    assert default_method(unresolved)[0] == "linearized"
    rc, out, _ = _run(capsys, ["infer", emp, csv, "--out", tmp_path / "o"])
    doc = json.loads((tmp_path / "o" / "posterior.json").read_text())
    assert rc == 0 and doc["method"] == "linearized"
    assert "method: linearized (the default with the empirical modelling-error covariance" in out
    rc, out, _ = _run(capsys, ["infer", emp, csv, "--ensemble", "300", "--force", "--out", tmp_path / "e"])
    assert json.loads((tmp_path / "e" / "posterior.json").read_text())["method"] == "ensemble"
    assert "method: ensemble (--ensemble given" in out
    rc, _, err = _run(capsys, ["infer", emp, csv, "--method", "linearized", "--ensemble", "300", "--out", tmp_path / "x"])
    assert rc == 2 and "--ensemble: only for the ensemble methods" in err


def test_an_internal_failure_is_not_called_bad_input(arc_files, tmp_path, capsys, monkeypatch):
    """A library that breaks down inside the work (SciPy's 'array must not contain infs or NaNs')
    is exit status 4 naming the step, not 'bad input' (2); our own checks stay 2."""
    import numpy as np
    import scipy.linalg

    import inference.estimation.methods as methods

    _, _, toml, csv, _ = arc_files

    def broken_fit(scenario, obs, settings, model=None):
        return scipy.linalg.cholesky(np.full((2, 2), np.nan))

    monkeypatch.setitem(methods._METHODS, "linearized", broken_fit)
    rc, _, err = _run(capsys, ["infer", toml, csv, "--method", "linearized", "--out", tmp_path / "x"])
    assert rc == 4, err
    assert "internal failure in estimate (inference/estimation/methods.py:" in err
    assert "array must not contain infs or NaNs" in err and "not a bad input" in err
    monkeypatch.undo()
    rc, _, err = _run(capsys, ["infer", toml, csv, "--method", "linearized", "--step", "-5", "--out", tmp_path / "y"])
    assert rc == 2 and "internal failure" not in err, err
