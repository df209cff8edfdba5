"""The benchmarks run: ``benchmarks/run_all.py --smoke`` runs every script at its smallest
size, each in its own process, so a change that breaks a benchmark fails here and not at the
next measuring session (about 45 s on the 2-core machine).  Only the exit status and the
structure of the output are checked (each script's figure lines and its ratio against the
peer measured in the same run, the summary table): a timing is never asserted in a test.

Left out of the smoke run, to keep it near a minute: ``bench_diagnose.py --kernel
empirical`` (the same script and path as the seed kernel's, ~20 s more), the ``--plan``
command inside ``bench_diagnose.py`` (~7 s), the Monte Carlo throughput, and the dense fit of
``bench_long_arcs.py`` (its one 10 h arc, the shortest its fixed 8 h firing allows, is fitted
chained only, so its chained / dense ratio line is not printed; ~7 s more)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"

NUMBER = r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?"

# per script: the lines it prints, each a figure and (where it has one) its ratio to the peer
LINES = {
    "bench_oed.py": [
        rf"single-segment +IPOPT local +{NUMBER} ms .*\| SLSQP\+FD +{NUMBER} ms .* ratio +{NUMBER}x \| "
        rf"global {NUMBER} s",
    ],
    "bench_propagation.py": [
        rf"build {NUMBER} s",
        rf"max \|r - r_brahe\| over 2 h: {NUMBER} m",
        rf"8 members on \d+ threads: {NUMBER} ms/member wall, {NUMBER} ms/member CPU",
        rf"brahe degree 30: DP54 {NUMBER} s, RKN1210 {NUMBER} s; brahe DP54 / member = {NUMBER}",
        rf"16 members: {NUMBER} s wall",
    ],
    "bench_inference.py": [
        rf"seed000-example-3h, \d+ members: {NUMBER} s .*thrust {NUMBER} \+/- {NUMBER}",
        rf"seed000-example-3h, linearized: {NUMBER} s .*; {NUMBER}x faster than the ensemble\)",
        rf"seed000-example-3h, batch: {NUMBER} s .*; {NUMBER}x faster than the ensemble\)",
    ],
    "bench_diagnose.py": [
        rf"diagnosis of a 3 h arc \(seed kernel\): {NUMBER} s wall \(\d+ model evaluations; .*\) = {NUMBER}x its "
        rf"peer, the base fit alone \({NUMBER} s\); named .*; plan in process {NUMBER} s",
    ],
    "bench_iterative_ensemble.py": [
        rf"seed000-example-3h, \d+ members: single update {NUMBER} s, ies {NUMBER} s \(\d+ iterations, "
        rf"(NOT )?converged\) = {NUMBER}x \(target <= 3x\); thrust {NUMBER} \+/- {NUMBER} against {NUMBER} \+/- {NUMBER}",
    ],
    "bench_full_design.py": [
        rf"prediction: {NUMBER} ms \(node linearisation {NUMBER} s, x{NUMBER}\)",
        rf"schedule --model full: {NUMBER} s for \d+ starts .* one start IPOPT {NUMBER} s .* vs SLSQP {NUMBER} s",
        rf"trade 2 points: --model full {NUMBER} s, --infer {NUMBER} s \(x{NUMBER}\)",
    ],
    "bench_inflight.py": [
        rf"inflight-40h: full fit of the first {NUMBER} h \(\d+ fixes\): {NUMBER} s, peak {NUMBER} GB",
        rf"inflight-40h: update to {NUMBER} h after the {NUMBER} h one: {NUMBER} s \(fit {NUMBER} s, prediction "
        rf"{NUMBER} s\) = {NUMBER}x the full fit \(fit alone {NUMBER}x; target <= 0.10\); peak {NUMBER} GB",
        rf"inflight-40h: replan from {NUMBER} h: {NUMBER} s \(\d+ candidates; target <= 60 s\), the whole process "
        rf"{NUMBER} s; peak {NUMBER} GB",
    ],
    "bench_long_arcs.py": [  # chained only (module docstring): no ratio line
        rf"10 h, 10-min fixes \(61\), chained: fit +{NUMBER} s, peak {NUMBER} GB; a1 {NUMBER} \+/- {NUMBER}",
    ],
}

# summary.json keys that every smoke run fills (the Monte Carlo, the empirical diagnosis, the
# plan command and the growth exponents are not in it)
FILLED = ("oed_local_ipopt_s", "oed_slsqp_over_ipopt", "propagation_ms_per_member", "brahe_over_member",
          "ensemble_example_s", "linearized_example_s", "ies_example_s", "ies_over_single_update", "diagnose_16h_s",
          "diagnose_16h_over_base_fit", "full_model_prediction_s", "full_model_schedule_s", "full_model_trade_speedup",
          "inflight_update_over_full_fit", "inflight_replan_s")


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("benchmarks") / "summary.json"
    proc = subprocess.run([sys.executable, str(BENCHMARKS / "run_all.py"), "--smoke", "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, (f"run_all.py --smoke: exit status {proc.returncode}\n"
                                  f"{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    return proc.stdout, out


def test_every_script_is_run():
    """A new benchmark script is added to run_all.py (and to LINES here)."""
    scripts = {p.name for p in BENCHMARKS.glob("bench_*.py")}
    assert scripts == set(LINES)
    text = (BENCHMARKS / "run_all.py").read_text()
    assert all(f'"{name}"' in text for name in scripts)


@pytest.mark.parametrize("script", sorted(LINES))
def test_script_prints_its_figures_and_ratios(smoke_run, script):
    stdout, _ = smoke_run
    missing = [p for p in LINES[script] if not re.search(p, stdout)]
    assert not missing, f"{script}: no line matching {missing} in\n{stdout}"


def test_summary_table(smoke_run):
    stdout, out = smoke_run
    table = json.loads(out.read_text())
    assert not [k for k in FILLED if table.get(k) in (None, {}, [])], table
    printed = json.loads(stdout[stdout.rindex("\n{\n"):])  # the table is printed last
    assert printed.keys() == table.keys()
