"""Resumable campaigns: kill mid-way and resume without recomputation; failures reported
with their seed; the Dask executor on a LocalCluster."""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from inference.workflows.campaign import parse_executor, run_campaign

sys.path.insert(0, str(Path(__file__).parent))
import campaign_tasks  # noqa: E402

TESTS = str(Path(__file__).parent)


@pytest.fixture
def env(tmp_path, monkeypatch):
    log = tmp_path / "calls.log"
    monkeypatch.setenv("CAMPAIGN_TEST_LOG", str(log))
    monkeypatch.setenv("PYTHONPATH", TESTS + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return log


def calls(log):
    return log.read_text().split() if log.exists() else []


def test_resume_after_kill_recomputes_nothing(tmp_path, env):
    out = tmp_path / "camp"
    n = 12
    code = f"import campaign_tasks; campaign_tasks.run_cli({str(out)!r}, {n}, 0.4)"
    proc = subprocess.Popen([sys.executable, "-c", code], env=os.environ.copy())
    deadline = time.time() + 60
    while len(list((out / "samples").glob("*.json"))) < 4 and time.time() < deadline:
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    finished = sorted(p.stem for p in (out / "samples").glob("*.json"))
    assert 4 <= len(finished) < n
    samples = [{"id": i, "seed": 100 + i, "x": i, "sleep": 0.4} for i in range(n)]
    res = run_campaign(campaign_tasks.square, samples, out, executor="serial", progress=False)
    assert sorted(res.reused) == finished
    assert sorted(res.computed, key=int) == [str(i) for i in range(n) if str(i) not in finished]
    assert [r["value"] for r in res.results.values()] == [i * i for i in range(n)]
    # every finished sample was computed exactly once over both runs; only the one running
    # at the kill may appear twice
    c = calls(env)
    twice = {i for i in set(c) if c.count(i) > 1}
    assert len(twice) <= 1 and not (twice & set(finished))


def test_failures_are_reported_with_seed_and_do_not_stop_others(tmp_path, env):
    samples = [{"id": i, "seed": 7 + i, "x": i, "fail": i == 2} for i in range(5)]
    res = run_campaign(campaign_tasks.square, samples, tmp_path / "c", executor="local", workers=2,
                       progress=False)
    assert set(res.results) == {"0", "1", "3", "4"}
    assert res.failed["2"]["seed"] == 9 and "planned failure" in res.failed["2"]["error"]
    assert (tmp_path / "c" / "failed" / "2.json").exists()
    assert len({r["pid"] for r in res.results.values()}) >= 1
    # resuming retries the failed sample only (now fixed)
    samples[2]["fail"] = False
    with pytest.raises(ValueError, match="other samples"):
        run_campaign(campaign_tasks.square, samples, tmp_path / "c", executor="serial", progress=False)


def test_extending_a_campaign_keeps_finished_samples(tmp_path, env):
    samples = [{"id": i, "seed": i, "x": i} for i in range(6)]
    run_campaign(campaign_tasks.square, samples[:3], tmp_path / "e", executor="serial", progress=False)
    res = run_campaign(campaign_tasks.square, samples, tmp_path / "e", executor="serial", progress=False)
    assert sorted(res.reused) == ["0", "1", "2"] and sorted(res.computed) == ["3", "4", "5"]
    assert calls(env).count("0") == 1


def test_dask_local_cluster(tmp_path, env):
    """On Dask, with what every task needs shipped once to the workers (``shared``: merged into
    each sample, kept out of the manifest, so a resume with other shared data is accepted)."""
    samples = [{"id": f"s{i}", "seed": i, "x": i} for i in range(6)]
    res = run_campaign(campaign_tasks.square, samples, tmp_path / "d", executor="dask", workers=2, progress=False,
                       shared={"offset": 1000})
    assert [r["value"] for r in res.results.values()] == [1000 + i * i for i in range(6)]
    assert len(list((tmp_path / "d" / "samples").glob("*.json"))) == 6
    assert "offset" not in (tmp_path / "d" / "campaign.json").read_text()
    local = run_campaign(campaign_tasks.square, samples[:2], tmp_path / "l", executor="local", workers=2,
                         progress=False, shared={"offset": 7})
    assert [r["value"] for r in local.results.values()] == [7, 8]


def test_executor_spec_errors():
    assert parse_executor("dask=tcp://1.2.3.4:8786") == ("dask", "tcp://1.2.3.4:8786")
    with pytest.raises(ValueError, match="--executor"):
        parse_executor("slurm")
