"""studies/calibration_campaign.py: the space-filling orbit design (every third of every
factor holds a third of the orbits), the sample list, the bootstrap over orbits, and the
campaign end to end on 2 samples (one quiet, one storm) of a 3 h arc, resumed."""

import csv
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from inference.workflows import auto_kernel
from oed.scenario import scenario_from_dict

_spec = importlib.util.spec_from_file_location(
    "calibration_campaign", Path(__file__).resolve().parents[2] / "studies" / "calibration_campaign.py")
cc = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cc)


def test_orbit_design_fills_every_third():
    pts = cc.orbit_points(64, seed=0)
    assert len(pts) == 64 and len({p["id"] for p in pts}) == 64
    for f, (lo, hi) in cc.BOX.items():
        x = np.array([p[f] for p in pts])
        assert lo <= x.min() and x.max() <= hi
        counts = np.histogram(x, bins=np.linspace(lo, hi, 4))[0]
        assert sorted(counts) == [21, 21, 22], f  # 64 Latin-hypercube bins split in thirds
    samples = cc.draws(pts, 16, 8, 8, 4, 16.0, 6.0, seed=0)
    kinds = [s["kind"] for s in samples]
    assert (kinds.count("quiet"), kinds.count("storm"), kinds.count("ensemble")) == (1024, 64, 16)
    assert len({s["id"] for s in samples}) == len(samples)
    for s in samples:
        if s["kind"] == "storm":
            a, b = s["truth_forces"]["storm_window_s"]
            assert 0.0 <= a and b <= 16 * 3600.0 and b - a == pytest.approx(6 * 3600.0) and s["truth_forces"]["storm_kp"] == 7.0
    assert all(0.0 <= s["raan_deg"] < 360.0 for s in samples)
    with pytest.raises(ValueError, match="storm_h: expected a storm of .0, 3. h inside the arc, got 6"):
        cc.draws(pts, 1, 1, 1, 0, 3.0, 6.0)


def test_bootstrap_over_orbits_sees_the_shared_offset():
    rng = np.random.default_rng(1)
    # 30 orbits x 10 draws; each orbit shifts its draws by a common N(0, 0.7) offset
    rows = [{"orbit": f"o{i}", "z": float(off + e)} for i, off in enumerate(rng.normal(0, 0.7, 30))
            for e in rng.normal(0, 1, 10)]
    s = cc.stratum_summary(rows)
    z = np.array([r["z"] for r in rows])
    assert s["count"] == 300 and s["orbits"] == 30 and s["mean"] == pytest.approx(z.mean())
    lo, hi = s["bootstrap_95"]["mean"]
    naive = s["mean_interval_95"][1] - s["mean_interval_95"][0]
    assert lo < z.mean() < hi and hi - lo > 1.4 * naive  # correlated draws: a wider interval than 1.96 s / sqrt(n)
    assert s["bootstrap_95"]["std"][0] < z.std(ddof=1) < s["bootstrap_95"]["std"][1]
    assert s["meets"]["std"] == (0.9 <= z.std(ddof=1) <= 1.1) and s["meets"]["mean"] == (abs(z.mean()) <= 0.15)
    wide = cc.stratum_summary([{**r, "z": 2.0 * r["z"]} for r in rows])  # a sigma reported half the error
    assert wide["meets"] == {"mean": abs(2 * z.mean()) <= 0.15, "std": False, "coverage": False}
    assert wide["coverage"]["1sigma"] == pytest.approx(np.mean(np.abs(z) <= 0.5))


def test_campaign_end_to_end_on_two_samples(make_scenario, tmp_path, monkeypatch):
    monkeypatch.setenv(auto_kernel.CACHE_ENV, str(tmp_path / "cache"))
    base = make_scenario(name="short", **{"maneuver.duration_h": 3.0, "maneuver.segments_h": [[0.0, 1.5]]})
    kw = dict(orbits=1, n_draws=1, storm_every=1, storm_draws=1, ensemble_every=0, storm_h=1.0, executor="serial",
              progress=False, kernel="auto")
    rep = cc.run_calibration_campaign(base, tmp_path / "c", **kw)
    assert rep["design"]["samples"] == 2 and rep["computed_now"] == 3 and not rep["failed"]
    point = cc.orbit_points(1)[0]
    assert cc.orbit_document(base, point)["inference"]["kernel"] == "empirical"  # the campaign's default
    doc = cc.orbit_document(base, point, kernel="auto")
    assert scenario_from_dict(doc).inference.drag_density == "nrlmsise"  # the default of the campaign
    orbit = scenario_from_dict(doc)
    assert orbit.truth.f107 == orbit.truth.f107a == point["f107_sfu"] and orbit.inference.kernel == "auto"
    assert orbit.orbit.semi_major_axis_m == pytest.approx(6378136.3 + 1e3 * point["altitude_km"])
    # the sample's kernel is the auto kernel of its orbit
    _, rec = auto_kernel.resolve_kernel(orbit)
    assert rec["cached"] is True and rep["calibration"] == {}
    # a trial's calibration option (--mean-bins model) reaches the kernel task and its own cache key
    trial = auto_kernel.kernel_task({"id": point["id"], "scenario_raw": doc, "calibration": {"mean_bins": "model"}})
    assert trial["hash"] == auto_kernel.kernel_hash(orbit, {"mean_bins": "model"}) != rec["hash"]
    assert not trial["cached"]
    with open(tmp_path / "c" / "samples.csv") as f:
        rows = list(csv.DictReader(f))
    assert sorted(r["kind"] for r in rows) == ["quiet", "storm"]
    for r in rows:
        z = (float(r["thrust_mean_um_s2"]) - 25.0) / float(r["thrust_sigma_um_s2"])
        assert float(r["z"]) == pytest.approx(z, rel=1e-12) and float(r["thrust_sigma_um_s2"]) > 0.0
        # the storm is not in the model: its z may be large (measured -6.1 here, +/-23 in the campaign)
        assert abs(z) < 6 or r["kind"] == "storm"
    quiet = next(r for r in rows if r["kind"] == "quiet")
    sample = (tmp_path / "c" / "samples" / "samples" / f"{quiet['id']}.json").read_text()
    assert str(rec["inference"]["gp_scale_um_s2"][0]) in (tmp_path / "c" / "samples" / "campaign.json").read_text()
    assert quiet["id"] in sample
    strata = {(s["factor"], s["stratum"]): s for s in rep["strata"]}
    assert strata[("all", "quiet")]["count"] == 1 and strata[("storm", "Kp 7 for 1 h")]["count"] == 1
    assert sum(strata[("altitude_km", t)]["count"] for t in cc.THIRDS) == 1
    t = rep["timing"]
    assert t["calibration_cpu_s"] > 0 and t["linearized"]["cpu_s"] > 0 and t["ensemble"]["samples"] == 0
    assert t["cpu_s"] == pytest.approx(t["calibration_cpu_s"] + 2 * t["linearized"]["cpu_s"])
    assert t["wall_2_cores_s"] == t["cpu_s"] / 2
    for name in ("calibration_campaign.json", "strata.csv", "calibration_campaign.png", "calibration_table.md"):
        assert (tmp_path / "c" / name).is_file(), name
    again = cc.run_calibration_campaign(base, tmp_path / "c", **kw)  # resumed: nothing recomputed
    assert again["computed_now"] == 0 and again["strata"] == rep["strata"]
