"""What planned measurements could detect, without data (``thrust-oed diagnose SCENARIO
--plan``): the minimum detectable strength of every candidate effect of the diagnosis and
the thrust bias it causes if missed (:mod:`inference.workflows.diagnose.power`), at the
nominal trajectory of the scenario and a schedule
(:meth:`inference.workflows.diagnose.fit.WhitenedProblem.nominal`)."""

from __future__ import annotations

import time

from inference.workflows.diagnose.workflow import (
    MIN_MEASUREMENTS,
    DiagnosisSettings,
    default_candidates,
    thrust_summary,
)
from inference.workflows.diagnose.fit import WhitenedProblem
from inference.workflows.diagnose.power import detectability
from oed.measurements import check_times

__all__ = ["PLAN_MODEL", "plan", "plan_problem"]

PLAN_MODEL = {"degree": 4}
"""The model of the plan's sensitivities: the detectability depends on the trajectory only
through its geometry (J2 sets it; the truncated field beyond is what the GP covers) and
on the modelling-error covariance of the same integration grid and step, so a degree-4
field gives the diagnosis' minimum detectable strengths (degree 30) to 0.1 %
(tests/workflows/test_diagnose_power.py) and builds in a few seconds instead of ~15 s.
With ``gravity_harmonics`` among the candidates (GP off) the plan uses the diagnosis' own
model."""


def plan(scenario, times_s=None, *, settings: DiagnosisSettings | None = None, degree=None, step_s=None) -> dict:
    """What planned measurements could detect, without data: the minimum detectable
    strength of every candidate and the thrust bias it causes if missed, at the nominal
    trajectory (:meth:`inference.workflows.diagnose.fit.WhitenedProblem.nominal`), with the
    sensitivities of :data:`PLAN_MODEL` unless ``degree`` is given (:func:`plan_problem`).

    Args:
        scenario: the scenario (its uniform schedule, or a designed schedule written into it).
        times_s: measurement times, s (default ``scenario.uniform_times_s()``).
        settings: ``alpha``, ``power`` and ``candidates`` of :class:`DiagnosisSettings`.
        degree, step_s: model gravity degree (default :data:`PLAN_MODEL`'s; given: the
            diagnosis' model at that degree) and integration step, s (default the diagnosis').

    Returns:
        ``{"scenario", "measurements", "duration_h", "alpha", "power", "thrust_sigma_um_s2",
        "detectability", "runtime_s"}`` (``detectability`` as in ``diagnosis.json``).
    """
    t0 = time.perf_counter()
    st = settings or DiagnosisSettings()
    cands = st.candidates or default_candidates(scenario)
    t = scenario.uniform_times_s() if times_s is None else times_s
    pb, fit = plan_problem(scenario, t, cands, degree=degree, step_s=step_s)
    return {"scenario": scenario.name, "measurements": int(pb.m), "duration_h": scenario.maneuver.duration_s / 3600,
            "alpha": st.alpha, "power": st.power,
            "thrust_sigma_um_s2": {q: v["sigma_um_s2"] for q, v in thrust_summary(scenario, fit).items()},
            "detectability": detectability(pb, fit, cands, st.alpha, st.power),
            "runtime_s": time.perf_counter() - t0}


def plan_problem(scenario, times_s, candidates, *, degree=None, step_s=None, drag_um_s2=None):
    """The plan's problem and its linearisation at the nominal trajectory, ``(problem, fit)``:
    the model of :data:`PLAN_MODEL`, or the diagnosis' own model when ``degree`` is given
    or gravity_harmonics is a candidate; the nominal drag is the prior centre unless
    ``drag_um_s2`` is given."""
    t = check_times(times_s, "times_s", min_count=MIN_MEASUREMENTS, duration_s=scenario.maneuver.duration_s)
    model = {"degree": degree, "step_s": step_s}
    if degree is None and "gravity_harmonics" not in candidates:  # gravity_harmonics is not screened
        model.update(PLAN_MODEL, harmonics_degree=PLAN_MODEL["degree"] + 1)
    pb, psi = WhitenedProblem.nominal(scenario, t, drag_um_s2=drag_um_s2, **model)
    return pb, pb.linearization_at(psi)
