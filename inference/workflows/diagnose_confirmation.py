"""Confirmation of a screened candidate effect and the choice among confirmed ones
(``thrust-oed diagnose``).

Each Holm-significant candidate is refitted with everything else (seed 000 Eq. 5 residuals
in the metric of Eqs. 9-10, :mod:`inference.workflows.diagnose_fit`); it is accepted when

1. the likelihood ratio ``LR = cost_before - cost_after`` is significant
   (``chi2.sf(LR, df) < alpha``) and BIC improves (``LR > df ln n``),
2. every estimate is plausible (within its bounds, or the bound within 2 sigma),
3. no estimate correlates with an already accepted effect parameter beyond
   ``max_correlation``, and
4. it improves the prediction of the held-out last part of the arc (both models refitted
   on the rest).

Among accepted candidates the one with the largest BIC gain is added; others within
``ambiguity_margin`` of it whose orthogonalised columns have a canonical correlation above
``max_correlation`` with it are ambiguous with it.  A named effect is preferred to
``empirical_1cpr`` when ambiguous (which is reported as "unexplained", never as a named effect).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from inference.dynamics.effects import get_effect
from inference.workflows.diagnose_statistics import canonical_correlation

__all__ = ["plausible", "max_correlation_with", "confirm", "select_addition"]


def plausible(fit, name: str) -> bool:
    """Every parameter of effect ``name`` within its bounds, or the bound within 2 sigma."""
    eff = get_effect(name)
    for q, (lo, hi) in zip(eff.parameter_set().names, eff.bounds):
        v, s = fit.value(q), fit.sigma(q)
        if not (lo - 2 * s <= v <= hi + 2 * s):
            return False
    return True


def max_correlation_with(fit, name: str, others) -> float:
    """Largest |correlation| between the parameters of effect ``name`` and those of the
    effects ``others`` in ``fit``'s covariance (0 when either side is empty)."""
    sd = np.sqrt(np.maximum(np.diag(fit.cov), 1e-300))
    C = fit.cov / sd[:, None] / sd[None, :]
    own = set(get_effect(name).parameter_set().names)
    theirs_names = {q for o in others for q in get_effect(o).parameter_set().names}
    mine = [i for i, n in enumerate(fit.names) if n in own]
    theirs = [i for i, n in enumerate(fit.names) if n in theirs_names]
    if not mine or not theirs:
        return 0.0
    return float(np.max(np.abs(C[np.ix_(mine, theirs)])))


def confirm(problem, fit, name: str, train_base, train_idx, test_idx, *, alpha: float,
            max_correlation: float) -> tuple[dict, object]:
    """Refit with effect ``name`` added and run the four checks of the module docstring.

    Args:
        problem: :class:`inference.workflows.diagnose_fit.WhitenedProblem`.
        fit: the current model's fit on all measurements.
        name: the candidate effect.
        train_base: the current model refitted on ``train_idx``.
        train_idx, test_idx: measurement indices of the training part and the held-out part.
        alpha: significance level of the likelihood-ratio test.
        max_correlation: largest accepted |correlation| with already accepted effects.

    Returns:
        ``(result dict, the refit on all measurements)``; ``result["passed"]`` says whether
        every check holds.
    """
    active = fit.active + (name,)
    f = problem.fit(active, fit.psi, fit.theta)
    df = len(f.names) - len(fit.names)
    LR = fit.cost - f.cost
    n = fit.n_data
    p_lr = float(stats.chi2.sf(max(LR, 0.0), df))
    dbic = LR - df * math.log(n)
    ok_values = plausible(f, name)
    corr = max_correlation_with(f, name, fit.active)
    ft = problem.fit(active, f.psi, f.theta, time_idx=train_idx)
    ho_base = problem.holdout_chi2(train_base, test_idx)
    ho_new = problem.holdout_chi2(ft, test_idx)
    checks = {
        "significant": p_lr < alpha and dbic > 0,
        "plausible": ok_values,
        "uncorrelated": corr < max_correlation,
        "predicts_better": ho_new < ho_base,
    }
    own = get_effect(name).parameter_set().names
    est = {q: {"value": f.value(q), "sigma": f.sigma(q)} for q in f.names if q in own}
    res = {"likelihood_ratio": LR, "df": df, "p_lr": p_lr, "delta_bic": dbic, "max_corr_accepted": corr,
           "holdout_chi2_before": ho_base, "holdout_chi2_after": ho_new, "checks": checks,
           "estimate": est, "chi2_dof_after": f.chi2_dof, "passed": all(checks.values())}
    return res, f


def select_addition(passed, *, ambiguity_margin: float, max_correlation: float):
    """The effect to add among the confirmed ones, and those ambiguous with it.

    Args:
        passed: ``(result, fit, candidate)`` triples of :func:`confirm` that passed, sorted
            by decreasing BIC gain (``candidate`` carries the screening ``_basis``).
        ambiguity_margin: relative BIC-gain margin within which two candidates compete.
        max_correlation: canonical correlation above which competing candidates are ambiguous.

    Returns:
        ``(chosen, group)``: the triple to add and the triples of its ambiguity group
        (``group[0]`` is the best by BIC; ``chosen`` is in ``group``).
    """
    best = passed[0]
    group = [best]
    for other in passed[1:]:
        close = best[0]["delta_bic"] - other[0]["delta_bic"] <= ambiguity_margin * abs(best[0]["delta_bic"])
        if close and canonical_correlation(best[2]["_basis"], other[2]["_basis"]) > max_correlation:
            group.append(other)
    chosen = best
    if get_effect(best[2]["name"]).reported_as == "unexplained":
        named_alt = [g for g in group if get_effect(g[2]["name"]).reported_as == "named"]
        if named_alt:
            chosen = named_alt[0]
    return chosen, group
