"""studies/kernel_check.py end to end on a 4 h arc with an explicit kernel: the JSON and the
figure are written and the JSON's ratio is the mean square of the arcs' normalised errors."""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
import tomli_w

_spec = importlib.util.spec_from_file_location(
    "kernel_check_study", Path(__file__).resolve().parents[2] / "studies" / "kernel_check.py")
study = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(study)


def test_study_writes_json_and_figure(make_scenario, tmp_path, capsys):
    sc = make_scenario(name="kc-arc", **{"maneuver.duration_h": 4.0, "maneuver.segments_h": [[0.5, 2.5]]})
    path = tmp_path / "arc.toml"
    path.write_text(tomli_w.dumps(sc.raw))
    assert study.main([str(path), "--arcs", "2", "--out", str(tmp_path / "out")]) == 0
    d = json.loads((tmp_path / "out" / "kernel_check.json").read_text())
    a1 = d["parameters"]["a1"]
    z = np.array(a1["normalised_errors"])
    assert z.size == 2 and a1["ratio"] == pytest.approx(np.mean(z**2), rel=1e-9)
    assert d["kernel"]["kernel"] == "explicit"
    assert (tmp_path / "out" / "kernel_check.png").stat().st_size > 10_000
    assert "realised / predicted" in capsys.readouterr().out
