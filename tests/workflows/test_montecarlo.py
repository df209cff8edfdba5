"""Monte Carlo calibration study on brahe data: a tiny run end to end, its resume, and the
normalised-error summary against closed-form normal coverage."""

import json

import numpy as np
import pytest

from inference.workflows.montecarlo import (
    draw_samples,
    montecarlo,
    summarize_normalized_errors,
)


def test_summary_of_standard_normal_errors():
    z = np.random.default_rng(0).standard_normal(20000)
    s = summarize_normalized_errors(z)
    assert abs(s["mean"]) < 0.03 and abs(s["std"] - 1) < 0.02
    for k, expected in ((1, 0.6827), (2, 0.9545), (3, 0.9973)):
        assert abs(s["coverage"][f"{k}sigma"] - expected) < 0.01
    assert s["ks_p_value"] > 0.01


def test_draws_follow_seed000_design():
    fixed = draw_samples(400, "fixed", seed=1)
    T = np.array([s["duration_h"] for s in fixed])
    a = np.array([s["thrust_um_s2"] for s in fixed])
    assert 2 <= T.min() and T.max() <= 16 and 0 <= a.min() and a.max() <= 40
    assert all(s["raan_deg"] is None for s in fixed)
    raan = np.array([s["raan_deg"] for s in draw_samples(400, "raan", seed=1)])
    assert 0 <= raan.min() and raan.max() < 360 and raan.std() > 80
    with pytest.raises(ValueError, match="variant"):
        draw_samples(3, "inclination")


def test_tiny_study_runs_and_resumes(tmp_path):
    out = tmp_path / "mc"
    res = montecarlo("seed000-example", "raan", samples=2, out=out, ensemble_size=300, executor="serial",
                     progress=False, duration_h=(2.0, 3.0))
    assert res["summary"]["count"] == 2 and res["computed_now"] == 2 and not res["failed"]
    rows = [json.loads(p.read_text()) for p in sorted((out / "campaign" / "samples").glob("*.json"))]
    for r in rows:
        assert np.isfinite(r["normalized_error"]) and r["thrust_sigma_um_s2"] > 0
        # a 1-1.5 h firing at up to 40 um/s^2 is recovered to within a few um/s^2
        assert abs(r["thrust_mean_um_s2"] - r["true_thrust_um_s2"]) < 5 * r["thrust_sigma_um_s2"] + 0.5
    again = montecarlo("seed000-example", "raan", samples=2, out=out, ensemble_size=300, executor="serial",
                       progress=False, duration_h=(2.0, 3.0))
    assert again["computed_now"] == 0 and again["reused"] == 2
    assert (out / "normalized_errors.png").exists() and (out / "samples.csv").exists()
    header, *lines = [line.split(",") for line in (out / "samples.csv").read_text().splitlines()]
    assert header[:2] == ["id", "seed"] and len(lines) == 2
    for line, r in zip(lines, rows):  # one row per sample, the JSON's values (None as an empty cell)
        cells = dict(zip(header, line))
        assert cells["id"] == r["id"] and cells["raan_deg"] == repr(r["raan_deg"])
        assert float(cells["normalized_error"]) == r["normalized_error"] and int(cells["seed"]) == r["seed"]


def test_draws_are_prefix_stable():
    # a 100-sample study can be extended to 500 without recomputing the first 100
    assert draw_samples(100, "raan", seed=2) == draw_samples(500, "raan", seed=2)[:100]
