"""Seed 001 Tables 1-3: the constant-interval columns to 4 significant digits, and the
optimised designs at or below the seed's optimised values with a small certified gap."""

import numpy as np
import pytest

from oed.design.problem import design_problem
from oed.design.schedule import schedule

# seed 001: (Constant, Optimized) analytical columns, um/s^2
TABLES = {
    "single-segment": {"drag": (0.0873, 0.0711), "a1": (0.1597, 0.1273)},
    "three-segment": {"drag": (0.1630, 0.1270), "a1": (0.2393, 0.1885), "a2": (0.1523, 0.1273),
                      "a3": (0.2442, 0.1935)},
    "three-segment-a2": {"drag": (0.1630, 0.1468), "a1": (0.2393, 0.2344), "a2": (0.1523, 0.1152),
                         "a3": (0.2442, 0.2662)},
}


@pytest.mark.parametrize("name", list(TABLES))
def test_constant_columns_reproduce_seed(name, builtin):
    pr = design_problem(builtin(name))
    sig = pr.sigma(pr.tau_nominal_s)
    for p, (const, _) in TABLES[name].items():
        # 4 significant digits, within one unit of the last digit
        assert abs(sig[p] - const) <= 1.0e-4 + 1e-12, (p, sig[p], const)


@pytest.fixture(scope="module")
def results():
    return {name: schedule(name, out=None, figures=False) for name in TABLES}


@pytest.mark.parametrize("name", list(TABLES))
def test_optimised_at_or_below_seed_with_small_gap(name, results, builtin):
    res = results[name]
    table = TABLES[name]
    crit = res["criterion"]
    if crit["name"] == "A":
        seed_value = sum(table[p][1] ** 2 for p in crit["parameters"])
    else:
        seed_value = table[crit["parameters"][0]][1] ** 2
    assert crit["value_optimized"] <= seed_value
    # the design satisfies its constraints
    tau = np.asarray(res["measurement_times_s"])
    assert tau.size == 50
    assert tau.min() >= 0 and tau.max() <= builtin(name).maneuver.duration_s
    assert np.diff(tau).min() >= 300.0 - 1e-6
    assert res["constraints"]["violations"] == []
    # certified bound below the design, gap under 2 %
    assert res["lower_bound"] <= crit["value_optimized"]
    assert 0 <= res["gap"] < 0.02
    assert res["success"]
    # about 20 % reduction of the minimised sigma, as the seed reports
    for p in crit["parameters"]:
        assert res["sigma_optimized"][p] < 0.9 * res["sigma_uniform"][p]
