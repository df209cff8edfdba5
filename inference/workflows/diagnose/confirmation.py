"""Confirmation of a screened candidate effect and the choice among confirmed ones
(``thrust-oed diagnose``).

Each Holm-significant candidate is refitted with everything else (seed 000 Eq. 5 residuals
in the metric of Eqs. 9-10, :mod:`inference.workflows.diagnose.fit`); it is accepted when

1. the likelihood ratio ``LR = cost_before - cost_after`` is significant at the level the
   screening gave it: ``chi2.sf(LR, r) * h < alpha`` with ``r`` the rank of its
   orthogonalised columns (the dof it can actually change: a start shift of a firing that
   begins at the epoch is not observable) and ``h`` its Holm factor;
2. every estimate is plausible (within its bounds, or the bound within 2 sigma);
3. no estimate correlates with an already accepted effect parameter beyond
   ``max_correlation``; and
4. it predicts measurements it was not fitted to better than the current model: the
   linearised K-fold cross-validation chi^2
   (:meth:`~inference.workflows.diagnose.fit.WhitenedProblem.cross_validation_chi2`) falls.
   The folds follow where the effect shows (:attr:`inference.dynamics.effects.Effect.signature`):
   a thrust effect lives in the firing and right after it, so its folds interleave (every
   fold keeps part of the firing, and a left-out arc end, where the effect has nothing new
   to say, cannot veto it); an arc-wide effect is held out in contiguous blocks, which it
   must predict from the rest of the arc (a term that only follows correlated noise does not).

The BIC gain ``LR - r ln n`` ranks the accepted candidates; the best and those that explain
the data as well (:func:`competes`: BIC gain within a margin of the best's and correlated
with it) are ambiguous with each other, also a correlated candidate too weak to pass on its
own (a rival: at low signal two aliases swap places from one noise draw to the next); the
group's best explanation is added (:func:`select_addition`).  A named effect is preferred
to ``empirical_1cpr`` when ambiguous (which is reported as "unexplained", never as a named
effect).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from inference.dynamics.effects import get_effect
from inference.workflows.diagnose.statistics import canonical_correlation

__all__ = ["CV_FOLDS", "competes", "confirm", "cv_folds", "max_correlation_with", "plausible", "select_addition"]

CV_FOLDS = 5
"""Folds of the cross-validation."""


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


def cv_folds(m: int, signature: str, k: int = CV_FOLDS) -> list[np.ndarray]:
    """Held-out measurement indices of the cross-validation folds.

    Args:
        m: number of measurements (time order).
        signature: ``"firing"`` (interleaved: fold j holds measurements j, j + k, ...) or
            ``"arc"`` (k contiguous blocks of nearly equal size).
        k: number of folds (2 <= k <= m).

    Example:
        >>> [f.tolist() for f in cv_folds(7, "firing", 3)], [f.tolist() for f in cv_folds(7, "arc", 3)]
        ([[0, 3, 6], [1, 4], [2, 5]], [[0, 1, 2], [3, 4], [5, 6]])
    """
    if not 2 <= k <= m:
        raise ValueError(f"k: expected 2 <= folds <= {m} measurements, got {k}")
    idx = np.arange(m)
    if signature == "firing":
        return [idx[j::k] for j in range(k)]
    if signature == "arc":
        return np.array_split(idx, k)
    raise ValueError(f"signature: expected 'firing' or 'arc', got {signature!r}")


def confirm(problem, fit, candidate: dict, *, alpha: float, max_correlation: float,
            cv_base: dict) -> tuple[dict, object]:
    """Refit with the candidate effect added and run the four checks of the module docstring.

    Args:
        problem: :class:`inference.workflows.diagnose.fit.WhitenedProblem`.
        fit: the current model's fit.
        candidate: the screening entry (``name``, ``df``, ``holm_factor``).
        alpha: family-wise significance level.
        max_correlation: largest accepted |correlation| with already accepted effects.
        cv_base: cache ``signature -> cross-validation chi^2 of fit`` (filled here).

    Returns:
        ``(result dict, the refit)``; ``result["passed"]`` says whether every check holds.
    """
    name = candidate["name"]
    eff = get_effect(name)
    f = problem.fit(fit.active + (name,), fit.psi, fit.theta)
    df = int(candidate["df"])
    LR = fit.cost - f.cost
    n = fit.n_data
    p_lr = float(stats.chi2.sf(max(LR, 0.0), df))
    folds = cv_folds(problem.m, eff.signature)
    if eff.signature not in cv_base:
        cv_base[eff.signature] = problem.cross_validation_chi2(fit, folds)
    cv_new = problem.cross_validation_chi2(f, folds)
    corr = max_correlation_with(f, name, fit.active)
    checks = {
        "significant": p_lr * candidate["holm_factor"] < alpha,
        "plausible": plausible(f, name),
        "uncorrelated": corr < max_correlation,
        "predicts_better": cv_new < cv_base[eff.signature],
    }
    own = eff.parameter_set().names
    est = {q: {"value": f.value(q), "sigma": f.sigma(q)} for q in f.names if q in own}
    res = {"likelihood_ratio": LR, "df": df, "p_lr": p_lr, "delta_bic": LR - df * math.log(n),
           "max_corr_accepted": corr, "cv_folds": f"{len(folds)} {'interleaved' if eff.signature == 'firing' else 'blocks'}",
           "cv_chi2_before": cv_base[eff.signature], "cv_chi2_after": cv_new, "checks": checks,
           "estimate": est, "chi2_dof_after": f.chi2_dof, "passed": all(checks.values())}
    return res, f


def competes(best_bic: float, other_bic: float, rho: float, *, margin: float, margin_chi2: float,
             min_correlation: float) -> bool:
    """Whether a candidate explains the data as well as the best: its BIC gain within
    ``max(margin |best|, margin_chi2)`` of the best's (the absolute margin decides at low
    signal, where a relative one is empty) and a canonical correlation of their
    orthogonalised columns above ``min_correlation`` (they explain the same residuals;
    uncorrelated ones can both be present and are screened again next step)."""
    return best_bic - other_bic <= max(margin * abs(best_bic), margin_chi2) and rho > min_correlation


def select_addition(passed, rivals=(), *, margin: float, margin_chi2: float, min_correlation: float):
    """The effect to add among the confirmed ones, and those ambiguous with it.

    The best confirmed candidate (by BIC gain) and every candidate that competes with it
    (:func:`competes`) form its ambiguity group; rivals (refitted, not significant on their
    own) join it when plausible.  The group's best BIC gain among the members that pass
    every check but significance (the group is significant through its best confirmed
    member) is added: two aliases of one signal share it, and the one with fewer
    parameters or the better fit is the better explanation.  A named effect is preferred
    to ``empirical_1cpr`` (reported as unexplained) within the group.

    Args:
        passed: ``(result, fit, candidate)`` triples of :func:`confirm` that passed, sorted
            by decreasing BIC gain (``candidate`` carries the screening ``_basis``).
        rivals: refitted triples that did not pass.
        margin, margin_chi2, min_correlation: of :func:`competes`.

    Returns:
        ``(chosen, group)``: the triple to add and the triples of its ambiguity group
        (``group[0]`` is the best confirmed one; ``chosen`` is in ``group``).
    """
    best = passed[0]
    group = [best]
    for other in list(passed[1:]) + [r for r in rivals if r[0]["checks"]["plausible"]]:
        rho = canonical_correlation(best[2]["_basis"], other[2]["_basis"])
        if competes(best[0]["delta_bic"], other[0]["delta_bic"], rho, margin=margin, margin_chi2=margin_chi2,
                    min_correlation=min_correlation):
            group.append(other)
    eligible = [g for g in group if all(v for k, v in g[0]["checks"].items() if k != "significant")]
    named = [g for g in eligible if get_effect(g[2]["name"]).reported_as == "named"]
    chosen = max(named or eligible, key=lambda g: g[0]["delta_bic"])
    return chosen, group
