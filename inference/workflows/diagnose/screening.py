"""Screening of the candidate effects of ``thrust-oed diagnose`` by the score test.

For each candidate not yet in the model, the score (Lagrange-multiplier) statistic of its
parameters at zero is

    LM = z^T P X (X^T P X)^+ X^T P z  ~  chi^2(rank)  under the null,

with z the whitened augmented residual of the current fit (seed 000 Eq. 5 residuals in the
metric of Eqs. 9-10, see :mod:`inference.workflows.diagnose.fit`), X the candidate's
whitened sensitivity columns and P the projector orthogonal to the estimated parameters'
columns.  p-values are Holm-corrected over the candidates of the step.
"""

from __future__ import annotations

import numpy as np
from scipy import stats

from inference.workflows.diagnose.power import orthogonal_basis
from inference.workflows.diagnose.statistics import holm

__all__ = ["screen"]


def screen(problem, fit, candidates, alpha: float) -> list[dict]:
    """Score test of every candidate effect at ``fit``.

    Args:
        problem: :class:`inference.workflows.diagnose.fit.WhitenedProblem`.
        fit: the current :class:`inference.workflows.diagnose.fit.Fit`.
        candidates: effect names to test (not in ``fit.active``).
        alpha: family-wise significance level (Holm).

    Returns:
        One dict per candidate: ``name, statistic, df, p_value, observable, p_holm,
        holm_factor`` (the multiplier of its raw p-value in Holm's step-down, k - rank),
        ``significant`` and, when observable, ``_basis`` (orthonormal basis of ``P X``,
        used to compare candidates; not reported).
    """
    out = []
    for name in candidates:
        _, U = orthogonal_basis(fit.Jw, problem.candidate_columns(fit, name))
        r = int(U.shape[1])
        if r == 0:
            out.append({"name": name, "statistic": 0.0, "df": 0, "p_value": 1.0, "observable": False})
            continue
        u = U.T @ fit.z
        lm = float(u @ u)
        out.append({"name": name, "statistic": lm, "df": r, "p_value": float(stats.chi2.sf(lm, r)),
                    "observable": True, "_basis": U})
    adj = holm([c["p_value"] for c in out])
    order = np.argsort([c["p_value"] for c in out], kind="stable")
    for rank, i in enumerate(order):
        out[i]["holm_factor"] = len(out) - rank
    for c, a in zip(out, adj):
        c["p_holm"] = float(a)
        c["significant"] = bool(a < alpha and c["observable"])
    return out
