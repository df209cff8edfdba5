"""Find the missing effect: fit the base model, measure the gap, screen the candidate
effects, confirm, add, repeat (``thrust-oed diagnose``).

The pieces, one module each:

* :mod:`inference.workflows.diagnose.fit`: the whitened least-squares fit of psi (seed 000
  Eq. 4) and effect parameters, in the metric of measurement noise plus the GP modelling
  error (seed 000 Eqs. 9-10), and its linearised cross-validation;
* :mod:`inference.workflows.diagnose.statistics`: the gap (chi^2/dof with its two-sided
  acceptance interval and Ljung-Box whiteness; "closed" when chi^2/dof <= the upper bound
  and the residuals are white), Holm's correction;
* :mod:`inference.workflows.diagnose.screening`: the score test of every candidate;
* :mod:`inference.workflows.diagnose.power`: the minimum detectable strength of every
  candidate (80 % power at the family-wise false-alarm level ``alpha``) and the thrust bias
  it causes if missed;
* :mod:`inference.workflows.diagnose.confirmation`: likelihood ratio, plausibility,
  correlation and cross-validation checks, and the choice among confirmed candidates (ambiguity);
* :mod:`inference.workflows.diagnose.report`: diagnosis.json, report.md, the tables and figures;
* :mod:`inference.workflows.diagnose.plan`: the same detectability without data, for planned
  measurements (``thrust-oed diagnose SCENARIO --plan``).

**Loop** (this module).  Stop when the gap is closed and no candidate is significant, when
nothing is significant, when nothing passes confirmation, or after ``max_steps`` additions.
A confirmed effect is named; it stays in the final model (the thrust reported after) only
when the gap was open before it was added or it moves a thrust by more than that thrust's
sigma, and, when ambiguous, every member of its group moves that thrust the same way beyond
its sigma (:func:`group_moves_thrust_alike`: the base thrust is then wrong whichever member is
true; members that disagree leave it out), or with ``keep_significant``: an effect that does
neither only costs thrust sigma.  An ambiguous effect reports the thrust each member of its group gives
(``ambiguity_details``); when they differ by more than their sigma the reported thrust
(``thrust_after``) is the envelope of the members' intervals
(:mod:`inference.workflows.diagnose.ambiguity`): members can mean different things by the
thrust (with ``mass_depletion`` a_k is the initial thrust, with ``thrust_drift`` the mean), so
they are not averaged, and whichever is true its interval is inside the reported one.
When the final gap is open the result says "gap NOT closed" with what is left, and its
``exit_status`` is :data:`GAP_NOT_CLOSED_EXIT`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from inference.dynamics.effects import EFFECT_NAMES, check_effect_names, get_effect
from inference.estimation.consistency import check_orbit_consistency
from inference.workflows.diagnose.ambiguity import ambiguity_envelope
from inference.workflows.diagnose.confirmation import competes, confirm, select_addition
from inference.workflows.diagnose.fit import Fit, WhitenedProblem
from inference.workflows.diagnose.power import DEFAULT_POWER, detectability
from inference.workflows.diagnose.screening import screen
from inference.workflows.diagnose.statistics import (
    canonical_correlation,
    gap_statistics,
)
from oed.measurements import check_times
from oed.parameters import thrust_name
from oed.results import plain

__all__ = [
    "GAP_NOT_CLOSED_EXIT",
    "Diagnosis",
    "DiagnosisSettings",
    "addition_cost",
    "default_candidates",
    "diagnose",
    "group_moves_thrust_alike",
    "thrust_summary",
]

MIN_MEASUREMENTS = 10
GAP_NOT_CLOSED_EXIT = 3
"""Exit status of ``thrust-oed diagnose`` when the final gap is open (chi^2/dof above its
bound or residuals not white): the model still misses something."""


def default_candidates(scenario) -> tuple[str, ...]:
    """Every registered effect, except gravity_harmonics when the GP modelling error is on:
    the GP already represents the truncated field (seed 000 Section 5), so testing it again
    counts it twice (measured: "found" in 27 % of 6-h arcs with nothing hidden when screened)."""
    return tuple(n for n in EFFECT_NAMES if not (n == "gravity_harmonics" and scenario.inference.process_noise))


@dataclass
class DiagnosisSettings:
    """Tuning of the workflow.

    Attributes:
        alpha: family-wise significance level of the screening, the LR test and the
            whiteness test: the false-alarm probability of the minimum detectable strengths.
        power: detection probability that defines the minimum detectable strength.
        max_steps: most effects added.
        max_confirm: most Holm-significant candidates refitted per step (by statistic).
        max_correlation: largest accepted |correlation| with an accepted effect.
        ambiguity_margin, ambiguity_chi2: relative and absolute (chi^2 units; default the 95 %
            point of chi^2(1)) BIC-gain margins within which candidates compete.
        ambiguity_correlation: canonical correlation above which competing candidates are
            ambiguous.
        max_iter: Gauss-Newton iteration limit.
        keep_significant: keep every confirmed effect in the final model, also one that
            neither closes a gap nor moves the thrust beyond its sigma.
        candidates: effects screened (``None``: :func:`default_candidates`).
    """

    alpha: float = 0.05
    power: float = DEFAULT_POWER
    max_steps: int = 4
    max_confirm: int = 4
    max_correlation: float = 0.9
    ambiguity_margin: float = 0.1
    ambiguity_chi2: float = 3.84
    ambiguity_correlation: float = 0.5
    max_iter: int = 30
    keep_significant: bool = False
    candidates: tuple[str, ...] | None = None

    def __post_init__(self):
        for key in ("alpha", "power"):
            if not 0 < getattr(self, key) < 1:
                raise ValueError(f"{key}: expected 0 < {key} < 1, got {getattr(self, key):g}")
        if not 0 < self.max_correlation <= 1:
            raise ValueError(f"max_correlation: expected 0 < rho <= 1, got {self.max_correlation:g}")
        for key in ("max_steps", "max_confirm", "max_iter"):
            v = getattr(self, key)
            if not (isinstance(v, (int, np.integer)) and v >= (0 if key == "max_steps" else 1)):
                raise ValueError(f"{key}: expected an integer >= {0 if key == 'max_steps' else 1}, got {plain(v)}")
        if self.candidates is not None:
            self.candidates = check_effect_names(self.candidates)


def thrust_summary(scenario, fit: Fit, true_thrust=None) -> dict:
    """Per thrust segment: estimate and sigma (um/s^2), and the true value and bias/sigma
    when ``true_thrust`` (um/s^2 per segment) is given."""
    out = {}
    for k in range(scenario.maneuver.n_segments):
        q = thrust_name(k)
        d = {"value_um_s2": fit.value(q), "sigma_um_s2": fit.sigma(q)}
        if true_thrust is not None:
            d["true_um_s2"] = float(true_thrust[k])
            d["bias_over_sigma"] = (d["value_um_s2"] - d["true_um_s2"]) / d["sigma_um_s2"]
        out[q] = d
    return out


def addition_cost(scenario, before: Fit, after: Fit, gap_before: dict) -> dict:
    """What adding an effect did: per thrust segment the change in units of the sigma
    before and the sigma ratio, whether the gap was open before (so it closes a gap) and
    whether it moved a thrust beyond its sigma."""
    tb, ta = thrust_summary(scenario, before), thrust_summary(scenario, after)
    seg = {q: {"change_um_s2": ta[q]["value_um_s2"] - b["value_um_s2"],
               "change_over_sigma": (ta[q]["value_um_s2"] - b["value_um_s2"]) / b["sigma_um_s2"],
               "sigma_before_um_s2": b["sigma_um_s2"], "sigma_after_um_s2": ta[q]["sigma_um_s2"],
               "sigma_ratio": ta[q]["sigma_um_s2"] / b["sigma_um_s2"]} for q, b in tb.items()}
    return {"thrust": seg, "closes_gap": not gap_before["closed"],
            "moves_thrust": any(abs(v["change_over_sigma"]) > 1.0 for v in seg.values())}


def group_moves_thrust_alike(costs: list[dict]) -> bool:
    """Whether every explanation of an ambiguity group (their :func:`addition_cost`) moves some
    thrust segment beyond its sigma the same way: then the base model's thrust is wrong
    whichever member is true, and the best member is kept (a lone effect: its own move)."""
    segs = costs[0]["thrust"]
    for q in segs:
        moves = [c["thrust"][q]["change_over_sigma"] for c in costs]
        if all(m > 1.0 for m in moves) or all(m < -1.0 for m in moves):
            return True
    return False


class Diagnosis:
    """The workflow on one set of measurements (see the module docstring).

    Args:
        scenario: the scenario (epoch, segments, priors, GP kernels, sigma).
        times_s: (m,) measurement times, s since the epoch (at least 10, increasing).
        positions_m: (m, 3) measured GCRF positions, m.
        covariance_m2: optional (m, 3, 3) per-fix GCRF noise covariances, m^2 (NaN: ``sigma_m``).
        settings: :class:`DiagnosisSettings`.
        degree, step_s: model gravity degree and integration step (defaults: scenario / forward model).
        true_thrust_um_s2: optional true thrust per segment, um/s^2 (for bias/sigma in the report).
    """

    def __init__(self, scenario, times_s, positions_m, settings: DiagnosisSettings | None = None, *,
                 covariance_m2=None, degree=None, step_s=None, true_thrust_um_s2=None, verbose: bool = False,
                 source: str = "measurements"):
        self.scenario = scenario
        self.settings = settings or DiagnosisSettings()
        if self.settings.candidates is None:
            self.settings = dataclasses.replace(self.settings, candidates=default_candidates(scenario))
        t = check_times(times_s, "times_s", min_count=MIN_MEASUREMENTS)
        P = np.asarray(positions_m, dtype=float)
        if P.shape != (t.size, 3):
            raise ValueError(f"positions_m: expected shape ({t.size}, 3), got {P.shape}")
        if not np.all(np.isfinite(P)):
            raise ValueError("positions_m: expected finite values")
        n_seg = scenario.maneuver.n_segments
        if true_thrust_um_s2 is None:
            self.true_thrust = None
        else:
            self.true_thrust = np.asarray(true_thrust_um_s2, float).reshape(-1)
            if self.true_thrust.size != n_seg:
                raise ValueError(f"true_thrust_um_s2: expected {n_seg} value(s), one per thrust segment, "
                                 f"got {self.true_thrust.size}")
        check_orbit_consistency(scenario, t, P, source)  # the data gate: orbit, units, epoch
        self.times_s, self.positions_m = t, P
        self.m = t.size
        self.problem = WhitenedProblem(scenario, t, P, covariance_m2=covariance_m2, degree=degree, step_s=step_s,
                                       max_iter=self.settings.max_iter, verbose=verbose)
        self.fits: list[Fit] = []

    def thrust_summary(self, fit: Fit) -> dict:
        """:func:`thrust_summary` with this diagnosis' true thrust."""
        return thrust_summary(self.scenario, fit, self.true_thrust)

    def _step(self, current: Fit, gap: dict, step: int, scr: list[dict]):
        """Confirm the shortlist of one step; ``(entry fields, chosen (result, fit, candidate)
        or None, ambiguity group)``."""
        st = self.settings
        shortlist = sorted([c for c in scr if c["significant"]], key=lambda c: -c["statistic"])[:st.max_confirm]
        for c in scr:
            c["verdict"] = "significant" if c["significant"] else ("not observable" if not c["observable"]
                                                                    else "not significant")
        if not shortlist or step == st.max_steps:
            return {"stop": ("gap closed, nothing significant" if gap["closed"] and not shortlist else
                             "nothing significant" if not shortlist else "max_steps reached")}, None, []
        ln_n = math.log(current.n_data)
        bic = {c["name"]: c["statistic"] - c["df"] * ln_n for c in scr if c["observable"]}  # LR ~ score
        top = max(shortlist, key=lambda c: bic[c["name"]])
        rivals = [c for c in scr if not c["significant"] and c["observable"]
                  and competes(bic[top["name"]], bic[c["name"]], canonical_correlation(top["_basis"], c["_basis"]),
                               margin=st.ambiguity_margin, margin_chi2=st.ambiguity_chi2,
                               min_correlation=st.ambiguity_correlation)]
        cv_base: dict = {}
        passed, refitted = [], []
        for c in shortlist + rivals:
            res, f = confirm(self.problem, current, c, alpha=st.alpha, max_correlation=st.max_correlation,
                             cv_base=cv_base)
            c["confirmation"] = res
            c["verdict"] = "passed" if res["passed"] else "rejected (" + ", ".join(
                k for k, v in res["checks"].items() if not v) + ")"
            (passed if res["passed"] else refitted).append((res, f, c))
        if not passed:
            return {"stop": "nothing passed confirmation"}, None, []
        passed.sort(key=lambda v: -v[0]["delta_bic"])
        chosen, group = select_addition(passed, refitted, margin=st.ambiguity_margin, margin_chi2=st.ambiguity_chi2,
                                        min_correlation=st.ambiguity_correlation)
        for g in group:
            g[2]["verdict"] = "added" if g is chosen else ("ambiguous with " + chosen[2]["name"])
        return {"added": chosen[2]["name"]}, chosen, group

    def run(self) -> dict:
        """The loop; returns the content of ``diagnosis.json``."""
        t_start = time.perf_counter()
        st = self.settings
        pb = self.problem
        base = pb.base_fit()
        fits, current = [base], base
        gaps = [gap_statistics(base, st.alpha)]
        detect = detectability(pb, base, st.candidates, st.alpha, st.power)
        steps, named, unexplained, ambiguous, costs, groups = [], [], [], [], {}, []
        for step in range(st.max_steps + 1):
            pool = [c for c in st.candidates if c not in current.active]
            if not pool:
                break
            scr = screen(pb, current, pool, st.alpha)
            fields, chosen, group = self._step(current, gaps[-1], step, scr)
            steps.append({"step": step, "model": list(current.active), "chi2_dof": current.chi2_dof,
                          "candidates": [_public(c) for c in scr], **fields})
            if chosen is None:
                break
            name = chosen[2]["name"]
            if len(group) > 1:
                names = [g[2]["name"] for g in group]
                ambiguous.append({"step": step, "names": names,
                                  "separated_by": "; ".join(sorted({get_effect(n).separated_by for n in names})),
                                  "thrust": {g[2]["name"]: thrust_summary(self.scenario, g[1]) for g in group}})
                groups.append((current, name, {g[2]["name"]: g[1] for g in group}))
            group_costs = [addition_cost(self.scenario, current, g[1], gaps[-1]) for g in group]
            cost = next(c for g, c in zip(group, group_costs) if g is chosen)  # chosen is in its group
            cost["ambiguous"] = len(group) > 1  # its thrust change is then one of several
            cost["group_agrees"] = group_moves_thrust_alike(group_costs)
            cost["kept"] = bool(st.keep_significant or cost["closes_gap"] or (cost["moves_thrust"] and cost["group_agrees"]))
            costs[name] = cost
            (unexplained if get_effect(name).reported_as == "unexplained" else named).append(name)
            current = chosen[1]
            fits.append(current)
            gaps.append(gap_statistics(current, st.alpha))
        final, final_gap = current, gaps[-1]
        kept = tuple(n for n in current.active if costs[n]["kept"])
        earlier = [i for i, f in enumerate(fits) if f.active == kept]
        if earlier:  # the kept set is a model fitted on the way (the base one at least)
            final, final_gap = fits[earlier[0]], gaps[earlier[0]]
        else:
            theta = current.theta.copy()
            for n in current.active:
                if n not in kept:
                    theta[pb.theta_slices[n]] = 0.0
            final = pb.fit(kept, current.psi, theta)
            final_gap = gap_statistics(final, st.alpha)
        self.fits = fits + ([final] if final is not current else [])  # the figures show base and final
        result = {
            "scenario": self.scenario.name,
            "measurements": int(self.m),
            "model": {"gravity_degree": pb.lin.degree, "step_s": pb.lin.step_max_s,
                      "process_noise": bool(self.scenario.inference.process_noise), "drag_density": self.scenario.inference.drag_density},
            "named_effects": named,
            "unexplained": unexplained,
            "final_model": list(final.active),
            "not_kept": [n for n in current.active if n not in kept],
            "costs": costs,
            "gap": [g["chi2_dof"] for g in gaps],
            "gap_details": gaps,
            "final_gap": final_gap,
            "gap_bounds": final_gap["bounds"],
            "gap_closed": bool(final_gap["closed"]),
            "status": "gap closed" if final_gap["closed"] else "gap NOT closed",
            "left": [] if final_gap["closed"] else _left(final_gap, steps),
            "exit_status": 0 if final_gap["closed"] else GAP_NOT_CLOSED_EXIT,
            "candidates": steps,
            "ambiguous": [a["names"] for a in ambiguous],
            "ambiguity_details": ambiguous,
            "detectability": detect,
            "alpha": st.alpha,
            "power": st.power,
            "thrust_before": self.thrust_summary(base),
            "thrust_after": {**self.thrust_summary(final),
                             **ambiguity_envelope(self.scenario, final, groups, self.true_thrust)},
            "final_parameters": {n: {"value": v, "sigma": final.sigma(n)} for n, v in zip(final.names, final.params)},
            "evaluations": pb.n_evaluations,
            "runtime_s": time.perf_counter() - t_start,
        }
        return result


def _left(gap: dict, steps: list[dict]) -> list[str]:
    """What an open gap leaves: the failed gap tests and the last step's candidates that
    were significant but not added."""
    out = list(gap["open"])
    if steps:
        last = steps[-1]
        for c in last["candidates"]:
            if c.get("significant") and c["name"] != last.get("added"):
                out.append(f"{c['name']}: score {c['statistic']:.1f} (Holm p {c['p_holm']:.2g}), {c['verdict']}")
        if not any(c.get("significant") for c in last["candidates"]):
            out.append("no registered candidate is significant")
    return out


def _public(c: dict) -> dict:
    return {k: v for k, v in c.items() if not k.startswith("_")}


def diagnose(scenario, times_s, positions_m, out_dir=None, *, settings: DiagnosisSettings | None = None,
             covariance_m2=None, degree=None, step_s=None, true_thrust_um_s2=None, figures: bool = True,
             verbose: bool = False, source: str = "measurements"):
    """Run the whole workflow; write ``diagnosis.json``, ``report.md`` and figures to
    ``out_dir`` when given.

    Args:
        scenario: :class:`oed.scenario.Scenario` (epoch, segments, priors, GP kernels, sigma).
        times_s: (m,) measurement times, s since the epoch.
        positions_m: (m, 3) measured GCRF positions, m.
        out_dir: directory for the outputs, or ``None`` to write nothing.
        covariance_m2: optional (m, 3, 3) per-fix GCRF noise covariances, m^2 (NaN or ``None``:
            the scenario's ``measurements.sigma_m``; :attr:`oed.measurements.MeasuredPositions.covariance_m2`).
        settings: :class:`DiagnosisSettings` (significance ``alpha``, ``max_steps``, ...).
        degree, step_s: model gravity degree and integration step, s (defaults: the scenario's).
        true_thrust_um_s2: optional true thrust per segment, um/s^2 (bias/sigma in the report).
        figures: write the figures with the outputs.
        verbose: print the steps.
        source: the data's name in messages (the data gate,
            :func:`inference.estimation.consistency.check_orbit_consistency`).

    Returns:
        ``(result, Diagnosis)``: ``result`` is the content of ``diagnosis.json``
        (``named_effects``, ``unexplained``, ``final_model``, ``costs``, ``gap`` (chi^2/dof
        per step) with ``final_gap``, ``status`` / ``left`` / ``exit_status``,
        ``detectability``, ``thrust_before`` / ``thrust_after``, ``candidates`` per step, ...).

    Example:
        >>> from inference import diagnose, simulate
        >>> from oed import load_scenario
        >>> sc = load_scenario("seed000-example")
        >>> m = simulate(sc).measurements()                                            # doctest: +SKIP
        >>> result, _ = diagnose(sc, m.times_s, m.positions_m)                          # doctest: +SKIP
        >>> result["named_effects"], result["status"]                                   # doctest: +SKIP
        (['third_body_moon'], 'gap closed')
    """
    d = Diagnosis(scenario, times_s, positions_m, settings, covariance_m2=covariance_m2, degree=degree, step_s=step_s,
                  true_thrust_um_s2=true_thrust_um_s2, verbose=verbose, source=source)
    result = d.run()
    if out_dir is not None:
        from inference.workflows.diagnose.report import write_outputs

        write_outputs(d, result, out_dir, figures=figures)
    return result, d
