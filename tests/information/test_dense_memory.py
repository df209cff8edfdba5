"""The dense full model refuses an arc too long for the machine before any work."""

from __future__ import annotations

import pytest


def test_a_full_model_too_large_for_the_machine_is_refused_before_any_work(monkeypatch):
    """The dense full model's covariance grows as the square of the arc (a week of 60 s steps:
    ~51 GB with the empirical covariance); a model that cannot fit is refused at once, naming
    the arc and the size, instead of failing hours later."""
    import inference.information.dense as dense
    from oed.scenario import load_scenario

    assert dense.dense_model_gb(168 * 60, True) == pytest.approx(8 * (168 * 60) ** 2 * 63 / 1e9)
    monkeypatch.setattr(dense, "MEMORY_FRACTION", 1e-4)  # a machine far too small for the 16 h arc
    with pytest.raises(ValueError, match=r"full-dynamics model of the 16 h arc \(960 steps.*grows as the square"):
        dense.DenseModel(load_scenario("seed000-example"), compiled=False)
