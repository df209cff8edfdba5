"""Find the missing effect: fit the base model, measure the gap, screen the candidate
effects, confirm, add, repeat (``thrust-oed diagnose``).

The pieces, one module each:

* :mod:`inference.workflows.diagnose_fit`: the whitened least-squares fit of psi (seed 000
  Eq. 4) and effect parameters, in the metric of measurement noise plus the GP modelling
  error (seed 000 Eqs. 9-10);
* :mod:`inference.workflows.diagnose_statistics`: the gap (chi^2/dof with its two-sided
  acceptance interval; "closed" when chi^2/dof <= the upper bound), Ljung-Box whiteness,
  Holm's correction;
* :mod:`inference.workflows.diagnose_screening`: the score test of every candidate;
* :mod:`inference.workflows.diagnose_confirmation`: likelihood ratio, BIC, plausibility,
  correlation and hold-out checks, and the choice among confirmed candidates (ambiguity);
* :mod:`inference.workflows.diagnose_report`: diagnosis.json, report.md and the figures.

**Loop** (this module).  Stop when the gap is closed and no candidate is significant, when
nothing is significant, when nothing passes confirmation, or after ``max_steps`` additions.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from inference.dynamics.effects import EFFECT_NAMES, check_effect_names, get_effect
from inference.estimation.consistency import check_orbit_consistency
from inference.workflows.diagnose_confirmation import confirm, select_addition
from inference.workflows.diagnose_fit import Fit, WhitenedProblem
from inference.workflows.diagnose_screening import screen
from inference.workflows.diagnose_statistics import gap_statistics
from oed.measurements import check_times
from oed.parameters import thrust_name
from oed.results import plain

__all__ = ["DiagnosisSettings", "Diagnosis", "diagnose"]

MIN_MEASUREMENTS = 10


@dataclass
class DiagnosisSettings:
    """Tuning of the workflow.

    Attributes:
        alpha: family-wise significance level of the screening and of the LR test.
        max_steps: most effects added.
        max_confirm: most Holm-significant candidates refitted per step (by statistic).
        max_correlation: largest accepted |correlation| with an accepted effect, and the
            canonical correlation above which two candidates are ambiguous.
        holdout_fraction: last fraction of the arc held out for the prediction check.
        ambiguity_margin: relative BIC-gain margin within which candidates compete.
        max_iter: Gauss-Newton iteration limit.
        candidates: effects screened (``None``: every registered effect, except
            gravity_harmonics when the GP modelling error is on: the GP already represents
            the truncated field, seed 000 Section 5, so testing it again counts it twice;
            measured: it is "found" in 27 % of 6-h arcs with nothing hidden when screened).
    """

    alpha: float = 0.01
    max_steps: int = 4
    max_confirm: int = 4
    max_correlation: float = 0.9
    holdout_fraction: float = 0.25
    ambiguity_margin: float = 0.1
    max_iter: int = 30
    candidates: tuple[str, ...] | None = None

    def __post_init__(self):
        if not 0 < self.alpha < 1:
            raise ValueError(f"alpha: expected 0 < alpha < 1, got {self.alpha:g}")
        if not 0 < self.holdout_fraction < 0.9:
            raise ValueError(f"holdout_fraction: expected 0 < f < 0.9, got {self.holdout_fraction:g}")
        if not 0 < self.max_correlation <= 1:
            raise ValueError(f"max_correlation: expected 0 < rho <= 1, got {self.max_correlation:g}")
        for key in ("max_steps", "max_confirm", "max_iter"):
            v = getattr(self, key)
            if not (isinstance(v, (int, np.integer)) and v >= (0 if key == "max_steps" else 1)):
                raise ValueError(f"{key}: expected an integer >= {0 if key == 'max_steps' else 1}, got {plain(v)}")
        if self.candidates is not None:
            self.candidates = check_effect_names(self.candidates)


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
            cands = tuple(n for n in EFFECT_NAMES
                          if not (n == "gravity_harmonics" and scenario.inference.process_noise))
            self.settings = dataclasses.replace(self.settings, candidates=cands)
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
        """Per thrust segment: estimate and sigma (um/s^2), and the true value and
        bias/sigma when known."""
        out = {}
        for k in range(self.scenario.maneuver.n_segments):
            q = thrust_name(k)
            d = {"value_um_s2": fit.value(q), "sigma_um_s2": fit.sigma(q)}
            if self.true_thrust is not None:
                d["true_um_s2"] = float(self.true_thrust[k])
                d["bias_over_sigma"] = (d["value_um_s2"] - d["true_um_s2"]) / d["sigma_um_s2"]
            out[q] = d
        return out

    def run(self) -> dict:
        """The loop; returns the content of ``diagnosis.json``."""
        t_start = time.perf_counter()
        st = self.settings
        pb = self.problem
        base = pb.base_fit()
        fits = [base]
        current = base
        gaps = [gap_statistics(base, st.alpha)]
        steps = []
        named, unexplained, ambiguous = [], [], []
        split = self.times_s[0] + (1.0 - st.holdout_fraction) * (self.times_s[-1] - self.times_s[0])
        train_idx = np.nonzero(self.times_s <= split)[0]
        test_idx = np.nonzero(self.times_s > split)[0]
        for step in range(st.max_steps + 1):
            pool = [c for c in st.candidates if c not in current.active]
            if not pool:
                break
            scr = screen(pb, current, pool, st.alpha)
            entry = {"step": step, "model": list(current.active), "chi2_dof": current.chi2_dof, "candidates": []}
            steps.append(entry)
            gap_closed = gaps[-1]["closed"]
            shortlist = sorted([c for c in scr if c["significant"]], key=lambda c: -c["statistic"])[:st.max_confirm]
            for c in scr:
                c["verdict"] = "significant" if c["significant"] else ("not observable" if not c["observable"]
                                                                        else "not significant")
            if not shortlist or step == st.max_steps:
                entry["candidates"] = [_public(c) for c in scr]
                entry["stop"] = ("gap closed, nothing significant" if gap_closed and not shortlist else
                                 "nothing significant" if not shortlist else "max_steps reached")
                break
            train_base = pb.fit(current.active, current.psi, current.theta, time_idx=train_idx)
            results = {}
            for c in shortlist:
                res, f = confirm(pb, current, c["name"], train_base, train_idx, test_idx, alpha=st.alpha,
                                 max_correlation=st.max_correlation)
                c["confirmation"] = res
                c["verdict"] = "passed" if res["passed"] else "rejected (" + ", ".join(
                    k for k, v in res["checks"].items() if not v) + ")"
                results[c["name"]] = (res, f, c)
            passed = sorted([v for v in results.values() if v[0]["passed"]], key=lambda v: -v[0]["delta_bic"])
            if not passed:
                entry["candidates"] = [_public(c) for c in scr]
                entry["stop"] = "nothing passed confirmation"
                break
            chosen, group = select_addition(passed, ambiguity_margin=st.ambiguity_margin,
                                            max_correlation=st.max_correlation)
            if len(group) > 1:
                names = [g[2]["name"] for g in group]
                ambiguous.append({"step": step, "names": names,
                                  "separated_by": "; ".join(sorted({get_effect(n).separated_by for n in names}))})
            for g in group:
                g[2]["verdict"] = "added" if g is chosen else ("ambiguous with " + chosen[2]["name"])
            entry["candidates"] = [_public(c) for c in scr]
            name = chosen[2]["name"]
            entry["added"] = name
            (unexplained if get_effect(name).reported_as == "unexplained" else named).append(name)
            current = chosen[1]
            fits.append(current)
            gaps.append(gap_statistics(current, st.alpha))
        self.fits = fits
        return {
            "scenario": self.scenario.name,
            "measurements": int(self.m),
            "model": {"gravity_degree": pb.lin.degree, "step_s": pb.lin.step_max_s,
                      "process_noise": bool(self.scenario.inference.process_noise)},
            "named_effects": named,
            "unexplained": unexplained,
            "gap": [g["chi2_dof"] for g in gaps],
            "gap_details": gaps,
            "gap_bounds": gaps[-1]["bounds"],
            "gap_closed": bool(gaps[-1]["closed"]),
            "candidates": steps,
            "ambiguous": [a["names"] for a in ambiguous],
            "ambiguity_details": ambiguous,
            "thrust_before": self.thrust_summary(base),
            "thrust_after": self.thrust_summary(current),
            "final_parameters": {n: {"value": v, "sigma": current.sigma(n)} for n, v in zip(current.names, current.params)},
            "evaluations": pb.n_evaluations,
            "runtime_s": time.perf_counter() - t_start,
        }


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
        (``named_effects``, ``unexplained``, ``gap`` (chi^2/dof per step) with ``gap_bounds``,
        ``thrust_before`` / ``thrust_after``, ``candidates`` per step, ...).

    Example:
        >>> from inference import diagnose, simulate
        >>> from oed import load_scenario
        >>> sc = load_scenario("seed000-example")
        >>> m = simulate(sc).measurements()                                            # doctest: +SKIP
        >>> result, _ = diagnose(sc, m.times_s, m.positions_m)                          # doctest: +SKIP
        >>> result["named_effects"], [round(g, 3) for g in result["gap"]]               # doctest: +SKIP
        (['third_body_moon'], [0.876, 0.823])
    """
    d = Diagnosis(scenario, times_s, positions_m, settings, covariance_m2=covariance_m2, degree=degree, step_s=step_s,
                  true_thrust_um_s2=true_thrust_um_s2, verbose=verbose, source=source)
    result = d.run()
    if out_dir is not None:
        from inference.workflows.diagnose_report import write_outputs

        write_outputs(d, result, out_dir, figures=figures)
    return result, d
