"""``verify --model full`` on a short arc: the full-dynamics model's predicted sigma against
the linearised inference (Gauss-Newton on brahe data, an independent code path) for the
uniform and a hand-made schedule with another segment end and a pitched thrust; the resume;
the checks of a schedule result; the command line's argument errors."""

import json

import numpy as np
import pytest

from inference.workflows.verify_full import (
    layout_scenario,
    schedule_layout,
    verify_full,
)
from oed.cli import main


@pytest.fixture(scope="module")
def arc(make_scenario, short_arc, builtin):
    """The short arc of seed 000's orbit with the kernel of seed000-calibrated (calibrate --error full)."""
    return make_scenario(short_arc, name="short-arc-calibrated", inference=builtin("seed000-calibrated").raw["inference"])


@pytest.fixture(scope="module")
def sched(arc):
    """A full-model schedule: interior times moved 2 min, firing to 1.4 h, pitched 10 deg."""
    tau = arc.uniform_times_s().copy()
    tau[1:-1] += 120.0
    return {"model": "full", "measurement_times_s": tau.tolist(), "segments_h": [[0.0, 1.4]],
            "thrust_pitch_deg": [10.0], "thrust_yaw_deg": [0.0], "criterion": {"name": "A"}}


@pytest.fixture(scope="module")
def run(tmp_path_factory, arc, sched):
    out = tmp_path_factory.mktemp("verify_full")
    return verify_full(arc, schedule_result=sched, out=out, draws=2, ensemble_draws=0, progress=False), out


def test_predicted_sigma_matches_the_linearised_inference(run):
    res, out = run
    assert res["ok"], res["warnings"]
    for kind in ("uniform", "optimized"):
        for p in ("drag", "a1"):
            s = res["summary"][kind][p]
            lin = s["linearized"]
            assert lin["draws"] == 2 and s["ensemble"] is None
            assert abs(lin["ratio_predicted_to_inferred"] - 1.0) < 0.10, (kind, p, s)
            assert lin["ratio_predicted_to_inferred"] == pytest.approx(s["sigma_predicted"] / lin["sigma_mean"])
    rows = [json.loads(f.read_text()) for f in sorted((out / "campaign" / "samples").glob("*.json"))]
    assert len(rows) == 4
    for r in rows:  # the layout reached truth and inference: the pitched thrust is recovered
        assert abs(r["linearized"]["normalized_error"]["a1"]) < 4.0, r
        assert r["linearized"]["converged"] is True
    a1 = [r["linearized"]["sigma"]["a1"] for r in rows]
    assert np.mean(a1) == pytest.approx(np.mean([res["summary"]["uniform"]["a1"]["linearized"]["sigma_mean"],
                                                 res["summary"]["optimized"]["a1"]["linearized"]["sigma_mean"]]))
    c = res["comparison"]["linearized"]["a1"]
    su, so = (res["summary"][k]["a1"]["linearized"]["sigma_mean"] for k in ("uniform", "optimized"))
    assert c["sigma_ratio_of_means"] == pytest.approx(so / su) and c["draws"] == 2
    chi2 = res["chi2"]["uniform"]["linearized"]
    assert chi2["draws"] == 2 and "GP modelling error" in chi2["metric"] and res["chi2"]["uniform"]["ensemble"] is None
    assert (out / "verify_full.png").stat().st_size > 10_000
    assert (out / "draws.csv").read_text().count("\n") == 1 + 4 * 2   # header + draws x schedules x parameters


def test_rerun_resumes_without_new_draws(run, arc, sched):
    res, out = run
    again = verify_full(arc, schedule_result=sched, out=out, draws=2, ensemble_draws=0, progress=False)
    assert again["computed_now"] == 0 and again["reused"] == 4
    assert again["summary"] == res["summary"]


def test_a_wrong_prediction_is_flagged(run, arc, sched):
    """A model with three times the GPS noise predicts too large a sigma: ``ok`` is False
    with a warning per parameter and schedule (the draws on disk are reused)."""
    from inference.information.design import full_model

    _, out = run
    wrong = verify_full(arc, schedule_result=sched, out=out, draws=2, ensemble_draws=0, progress=False,
                        model=full_model(arc, sigma_m=3 * arc.measurements.sigma_m))
    assert wrong["computed_now"] == 0 and not wrong["ok"]
    assert len(wrong["warnings"]) == 4 and all("outside 1 +/- 0.1" in w for w in wrong["warnings"])
    assert wrong["summary"]["uniform"]["a1"]["linearized"]["ratio_predicted_to_inferred"] > 1.1


def test_schedule_result_is_checked(arc, sched):
    lay = schedule_layout(arc, sched)
    assert lay["angles_deg"].tolist() == [[10.0, 0.0]] and lay["segments_s"].tolist() == [[0.0, 5040.0]]
    sc = layout_scenario(arc, lay["segments_s"], lay["angles_deg"])
    assert sc.maneuver.segments_h == ((0.0, 1.4),) and sc.maneuver.thrust_pitch_deg == (10.0,)
    with pytest.raises(ValueError, match="model 'full'"):
        schedule_layout(arc, {**sched, "model": "cw"})
    with pytest.raises(ValueError, match="segment"):
        schedule_layout(arc, {**sched, "segments_h": [[0.0, 0.5], [1.0, 1.4]]})
    with pytest.raises(ValueError, match="19 measurements"):
        schedule_layout(arc, {**sched, "measurement_times_s": [0.0, 600.0, 10800.0]})
    with pytest.raises(ValueError, match="thrust_yaw_deg"):
        schedule_layout(arc, {**sched, "thrust_yaw_deg": [0.0, 1.0]})
    with pytest.raises(ValueError, match="outside the maneuver"):
        schedule_layout(arc, {**sched, "measurement_times_s": sched["measurement_times_s"][:-1] + [20000.0]})


@pytest.mark.parametrize("argv, option", [
    (["verify", "single-segment", "--model", "full", "--draws", "1"], "--draws"),
    (["verify", "single-segment", "--model", "full", "--draws", "2", "--ensemble-draws", "3"], "--ensemble-draws"),
    (["verify", "single-segment", "--model", "full", "--executor", "ray"], "--executor"),
    (["verify", "single-segment", "--draws", "5"], "--draws"),
    (["verify", "single-segment", "--model", "full", "--schedule", "{cw}"], "--schedule"),
    (["trade", "single-segment", "--vary", "measurements.count=20,40", "--model", "full", "--parameters", "a9"],
     "--parameters"),
])
def test_bad_option_is_refused_before_any_work(tmp_path, capsys, argv, option):
    cw = tmp_path / "cw.json"
    cw.write_text(json.dumps({"model": "cw", "measurement_times_s": [0.0, 36000.0], "segments_h": [[0.0, 5.0]]}))
    argv = [a.format(cw=cw) for a in argv] + ["--out", str(tmp_path / "o")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"error: {option}" in err, err
    assert "model 'full'" in err or option != "--schedule"
    assert not (tmp_path / "o").exists()


def test_unknown_model_is_refused_by_the_parser(capsys):
    for argv in (["verify", "single-segment"], ["trade", "single-segment", "--vary", "measurements.count=20,40"]):
        with pytest.raises(SystemExit) as exc:
            main(argv + ["--model", "exact", "--out", "/tmp/never"])
        assert exc.value.code == 2
        assert "--model" in capsys.readouterr().err
