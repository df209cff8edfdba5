"""``schedule --model full`` on an arc whose dense full model does not fit in memory: the plan's
posterior predicted on the chained covariance, said plainly to be a prediction, not an
optimisation (the prediction itself is checked against the fit of brahe truth in
``tests/estimation/test_long_arc.py``)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import inference.information.dense as dense
from inference.information.chained_prediction import predict_chained
from oed.cli import main


@pytest.fixture(scope="module")
def day_and_a_half_toml(tmp_path_factory):
    from oed.scenario import builtin_toml

    text = builtin_toml("seed000-example").replace('name = "seed000-example"', 'name = "day-and-a-half"')
    text = text.replace("duration_h = 16.0", "duration_h = 36.0").replace("interval_min = 10.0", "interval_min = 60.0")
    text = text.replace("min_spacing_min = 5.0\n", "")
    path = tmp_path_factory.mktemp("sc") / "long.toml"
    path.write_text(text)
    return path


def test_schedule_full_predicts_a_plan_too_long_for_the_dense_model(day_and_a_half_toml, tmp_path, monkeypatch, capsys):
    from oed.scenario import load_scenario

    monkeypatch.setattr(dense, "MEMORY_FRACTION", 1e-9)  # as if the machine had no room for the dense model
    assert "would hold" in dense.dense_model_refusal(load_scenario(str(day_and_a_half_toml)))
    assert main(["schedule", str(day_and_a_half_toml), "--model", "full", "--out", str(tmp_path)]) == 0
    cap = capsys.readouterr()
    assert "NOT optimised" in cap.err and "would hold" in cap.err
    assert "predicted the plan on the full model (chained covariance, 2 chunks, 37 fixes" in cap.out
    res = json.loads((tmp_path / "result.json").read_text())
    assert res["model"] == "full-chained" and res["optimized"] is False
    direct = predict_chained(load_scenario(str(day_and_a_half_toml)))
    for p in ("a1", "drag"):
        assert res["sigma_predicted"][p] == pytest.approx(direct["sigma"][p], rel=1e-9)
        assert res["sigma_predicted"][p] < 0.5 * res["prior_sigma"][p]
        assert f"{res['sigma_predicted'][p]:11.4g}" in cap.out
    assert np.allclose(res["measurement_times_s"], np.arange(0.0, 36 * 3600.0 + 1, 3600.0))


def test_predict_chained_bad_times(day_and_a_half_toml):
    from oed.scenario import load_scenario

    sc = load_scenario(str(day_and_a_half_toml))
    with pytest.raises(ValueError, match="times_s: expected at least two"):
        predict_chained(sc, [0.0])
    with pytest.raises(ValueError, match=r"times_s: expected increasing times within the arc \[0, 129600\] s"):
        predict_chained(sc, [0.0, 200000.0])
