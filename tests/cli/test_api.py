"""The Python API for notebook users: ``from oed import load_scenario, schedule`` and
``from inference import simulate, infer, diagnose`` (loaded on first use)."""

import subprocess
import sys

import numpy as np


def test_exports_are_the_workflow_functions_and_load_lazily():
    import inference
    import oed
    from inference.estimation.methods import infer
    from inference.truth.simulate import simulate_truth
    from inference.workflows.diagnose import diagnose

    assert inference.infer is infer and inference.simulate is simulate_truth and inference.diagnose is diagnose
    from oed.design.schedule import schedule

    assert oed.schedule is schedule
    # importing a layer does not load the workflows through the package's exports
    code = ("import sys, inference.dynamics, oed; "
            "assert 'inference.workflows.diagnose' not in sys.modules; "
            "assert 'inference.estimation.methods' not in sys.modules; "
            "assert 'oed.design.schedule' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)
    try:
        inference.simulation
    except AttributeError as exc:
        assert "simulate, infer, diagnose" in str(exc)
    else:
        raise AssertionError("an unknown name must raise AttributeError")


def test_schedule_reproduces_seed001_table1():
    from oed import schedule

    res = schedule("single-segment", figures=False, multistart=0)
    # seed 001 Table 1, single segment: constant interval 0.1597, optimised 0.1273 um/s^2
    assert abs(res["sigma_uniform"]["a1"] - 0.1597) <= 1e-4
    assert res["sigma_optimized"]["a1"] <= 0.1273


def test_seed000_example_end_to_end():
    """The Python API end to end with fast settings (300 members; docs/tutorial.md shows the same calls)."""
    from inference import infer, simulate
    from oed import load_scenario

    sc = load_scenario("seed000-example")
    truth = simulate(sc)
    post = infer(sc, truth.measurements(), ensemble_size=300, seed=0, progress=False)
    mean, sigma = post.estimate("a1")
    print(f"thrust {mean:.2f} +/- {sigma:.2f} um/s^2")
    # seed 000 Section 7: 25 um/s^2 recovered with a ~0.3 um/s^2 error bar
    assert abs(mean - 25.0) < 3 * sigma, (mean, sigma)
    assert 0.15 <= sigma <= 0.45
    assert np.isfinite(post.fit["chi2_per_dof"])
