"""The thrust a diagnosis reports when its ambiguity group's explanations disagree: the
envelope of their 1-sigma intervals, carried to the final model (re-derived by hand here)."""

from __future__ import annotations

import types

import pytest

from inference.workflows.diagnose.ambiguity import ambiguity_envelope

SC = types.SimpleNamespace(maneuver=types.SimpleNamespace(n_segments=1))


def _fit(active, a1, sigma):
    return types.SimpleNamespace(active=tuple(active), value=lambda q: a1, sigma=lambda q: sigma)


def test_members_that_disagree_give_the_envelope_of_their_intervals():
    before = _fit((), 25.61, 0.04)  # the base fit: every member says it is wrong
    drift, mass = _fit(("thrust_drift",), 25.58, 0.04), _fit(("mass_depletion",), 25.20, 0.11)
    members = {"mass_depletion": mass, "thrust_drift": drift}
    # neither kept: the final model is the base one; member i's thrust is the final's + (a_i - a_before)
    env = ambiguity_envelope(SC, before, [(before, "mass_depletion", members)], true_thrust=[25.0])["a1"]
    lo, hi = 25.20 - 0.11, 25.58 + 0.04
    assert env["value_um_s2"] == pytest.approx((lo + hi) / 2) and env["sigma_um_s2"] == pytest.approx((hi - lo) / 2)
    assert env["bias_over_sigma"] == pytest.approx(((lo + hi) / 2 - 25.0) / ((hi - lo) / 2))
    assert env["members"]["mass_depletion"]["value_um_s2"] == pytest.approx(25.20)
    assert env["final_model"] == {"value_um_s2": 25.61, "sigma_um_s2": 0.04}
    # the chosen member kept, and a later addition moved the thrust by +0.1 and doubled its sigma:
    final = _fit(("mass_depletion", "srp"), 25.30, 0.22)
    env = ambiguity_envelope(SC, final, [(before, "mass_depletion", members)])["a1"]
    alt_drift, sig_drift = 25.30 + 25.58 - 25.20, 0.04 * 0.22 / 0.11
    lo, hi = 25.30 - 0.22, alt_drift + sig_drift
    assert env["members"]["thrust_drift"]["value_um_s2"] == pytest.approx(alt_drift)
    assert env["members"]["thrust_drift"]["sigma_um_s2"] == pytest.approx(sig_drift)
    assert env["value_um_s2"] == pytest.approx((lo + hi) / 2) and env["sigma_um_s2"] == pytest.approx((hi - lo) / 2)
    assert "bias_over_sigma" not in env


def test_members_that_agree_leave_the_final_thrust_alone():
    before = _fit((), 25.0, 0.3)
    members = {"srp": _fit(("srp",), 25.05, 0.3), "drag_variation": _fit(("drag_variation",), 25.2, 0.6)}
    assert ambiguity_envelope(SC, before, [(before, "srp", members)]) == {}  # differ by 0.15 < 0.3
    assert ambiguity_envelope(SC, before, []) == {}
