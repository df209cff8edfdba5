"""studies/campaign_replicate.py: a stratum's orbits, the per-orbit comparison that tells an
orbit property from draw noise, and the replication end to end on a short arc reusing the
campaign's calibration."""

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from inference.workflows import auto_kernel

STUDIES = Path(__file__).resolve().parents[2] / "studies"
sys.path.insert(0, str(STUDIES))  # the study imports calibration_campaign as a script does
_spec = importlib.util.spec_from_file_location("campaign_replicate", STUDIES / "campaign_replicate.py")
cr = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cr)


def test_select_takes_one_third_of_a_factor():
    pts = cr.orbit_points(64, seed=0)
    mid = cr.select(pts, "inclination_deg=middle")
    assert len(mid) == 21 and all(98 / 3 <= p["inclination_deg"] < 196 / 3 for p in mid)
    thirds = [cr.select(pts, f"altitude_km={t}") for t in cr.THIRDS]
    assert sorted(len(t) for t in thirds) == [21, 21, 22] and {p["id"] for t in thirds for p in t} == {
        p["id"] for p in pts}
    assert cr.select(pts, None) == pts
    for bad in ("inclination=middle", "altitude_km=top", "altitude_km"):
        with pytest.raises(ValueError, match="stratum: expected FACTOR=THIRD"):
            cr.select(pts, bad)


def test_compare_tells_an_orbit_property_from_draw_noise():
    rng = np.random.default_rng(3)
    offset = rng.normal(0.0, 0.8, 40)  # each orbit's own bias, the same in both draw sets
    orbit = {f"o{i}": [float(offset[i] + e) for e in rng.normal(0, 1, 16)] for i in range(40)}
    again = {f"o{i}": [float(offset[i] + e) for e in rng.normal(0, 1, 16)] for i in range(40)}
    fresh = {f"o{i}": [float(e) for e in rng.normal(0, 1, 16)] for i in range(40)}
    prop = cr.compare(orbit, again)["per_orbit"]["mean_z_pearson"]
    noise = cr.compare({k: [float(e) for e in rng.normal(0, 1, 16)] for k in orbit}, fresh)
    assert prop > 0.8 and abs(noise["per_orbit"]["mean_z_pearson"]) < 0.4
    pooled = np.concatenate([orbit[k] + again[k] for k in orbit])
    c = cr.compare(orbit, again)
    assert c["pooled"]["count"] == 1280 and c["pooled"]["mean"] == pytest.approx(pooled.mean())
    assert c["pooled"]["std"] == pytest.approx(pooled.std(ddof=1)) and c["orbits_in_both"] == 40
    table = cr.markdown({"compare": c})
    assert "| pooled | 1280 (40) |" in table and "Pearson r" in table


def test_replication_end_to_end_reuses_the_campaign_kernel(make_scenario, tmp_path, monkeypatch):
    monkeypatch.setenv(auto_kernel.CACHE_ENV, str(tmp_path / "cache"))
    cc = sys.modules["calibration_campaign"]
    base = make_scenario(name="short", **{"maneuver.duration_h": 3.0, "maneuver.segments_h": [[0.0, 1.5]]})
    toml = tmp_path / "short.toml"
    toml.write_text(tomli_w.dumps(base.raw))
    kw = dict(orbits=1, n_draws=1, storm_every=0, storm_draws=0, ensemble_every=0, executor="serial", progress=False)
    cc.run_calibration_campaign(base, tmp_path / "c", **kw)
    args = ["--campaign", str(tmp_path / "c"), "--base", str(toml), "--orbits", "1", "--draws", "2",
            "--draw-seed", "7", "--workers", "1", "--out", str(tmp_path / "r")]
    assert cr.main(args) == 0
    rep = json.loads((tmp_path / "r" / "replicate.json").read_text())
    assert rep["kernels_reused"] == 1 and rep["draw_seed"] == 7 and rep["failed"] == []
    c = rep["compare"]
    assert c["original"]["count"] == 1 and c["replication"]["count"] == 2 and c["pooled"]["count"] == 3
    fresh = json.loads((tmp_path / "r" / "samples" / "campaign.json").read_text())["samples"]
    first = json.loads((tmp_path / "c" / "samples" / "campaign.json").read_text())["samples"]
    assert {s["raan_deg"] for s in fresh}.isdisjoint({s["raan_deg"] for s in first})  # fresh draws
    # the kernel was the campaign's: the replication's samples name its error series
    series = json.loads((tmp_path / "c" / "kernels" / "samples" / "o000.json").read_text())["inference"]["error_series"]
    assert all(s["scenario_raw"]["inference"]["error_series"] == series for s in fresh)
    assert (tmp_path / "r" / "replicate.md").is_file()
    # one orbit: it sits in one third of each factor, and only there
    assert [r["count"] for r in rep["strata"]] == [2, 2, 2] and len({r["factor"] for r in rep["strata"]}) == 3
    with pytest.raises(SystemExit):
        cr.main(["--draw-seed", "0"])  # the campaign's own draws again
