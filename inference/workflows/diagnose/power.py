"""What the data could have seen: the minimum detectable strength of every candidate effect
of ``thrust-oed diagnose`` and the thrust bias it would cause if missed.

**Power of the screening.**  With effect e present at scaled strength ``theta`` (its
natural parameters divided by the registry scales), the whitened residual of the base fit
is noise plus ``P X theta`` (``X`` the effect's whitened sensitivity columns, ``P`` the
projector orthogonal to the estimated parameters' columns, seed 000 Eqs. 5 and 9-10 in the
metric of :mod:`inference.workflows.diagnose.fit`), so the score statistic of
:mod:`inference.workflows.diagnose.screening` is non-central chi^2 with ``r`` dof (the rank
of ``P X``) and noncentrality

    lambda(theta) = |P X theta|^2.

The screening names an effect when its Holm-adjusted p-value is below ``alpha``; for the
only effect present that is ``p < alpha / k`` (k candidates screened), i.e. the statistic
above ``c = chi2.isf(alpha / k, r)``, so ``alpha`` is the family-wise false-alarm
probability.  The noncentrality ``lambda*`` detected with probability ``power`` solves
``ncx2.sf(c, r, lambda*) = power``, and the minimum detectable strength along a unit
direction ``u`` of the scaled parameters is ``sqrt(lambda* / |P X u|^2)``.

**Bias if missed.**  Left out of the model, the effect moves the base estimate by the
least-squares projection of its signature, ``delta = (J^T J)^-1 J^T L^-1 (f(psi, theta) -
f(psi, 0))`` (J the whitened augmented Jacobian of the fit, L the Cholesky factor of R);
its thrust rows are the thrust bias.  For an effect that is not linear in its parameters
(:attr:`inference.dynamics.effects.Effect.linear`) the signature is the model's own
difference at the strength (one model evaluation), not its first-order term ``X theta``: a
pointing error of angle y takes ``a (1 - cos y)`` from the thrust along its planned
direction, which the linear term (zero along track) misses.

**Told apart from its alias.**  Detected is not named: an effect whose signature another
candidate f nearly shares is reported ambiguous with f (the confirmation's near-tie).  Its
*alias* is the named candidate whose orthogonalised columns have the largest canonical correlation
with its own, and the strength at which it is told apart from that alias is the minimum
detectable strength with the alias' columns added to the base model's span (``P_f X``
instead of ``P X``): the score test of the effect in a model that already has f.  Where that
strength is many times the minimum detectable one (``thrust_drift`` and ``mass_depletion`` on
one firing differ only in curvature), the data will name the pair, not one of them.

The same functions serve the data (at the base fit of :class:`~inference.workflows.diagnose.Diagnosis`)
and the plan (at the nominal trajectory of a scenario and a schedule, no data:
:func:`inference.workflows.diagnose.plan`).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from scipy import optimize, stats

from inference.dynamics.effects import get_effect
from inference.workflows.diagnose.statistics import canonical_correlation
from oed.measurements import measurement_vector
from oed.parameters import is_thrust

__all__ = [
    "DEFAULT_POWER",
    "EffectGeometry",
    "detectability",
    "detection_threshold",
    "minimum_detectable_along",
    "nearest_alias",
    "noncentrality_for_power",
    "separable_along",
    "orthogonal_basis",
]

DEFAULT_POWER = 0.8
"""Detection probability that defines the minimum detectable strength."""


def orthogonal_basis(Jw: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``P X`` (the columns ``X`` with the span of ``Jw`` removed) and an orthonormal basis
    of its range (rank by singular values above 1e-8 of the largest, and 1e-10).

    Args:
        Jw: (n, p) whitened augmented Jacobian of a fit.
        X: (n, d) whitened candidate columns (scaled parameters).

    Returns:
        ``(PX (n, d), U (n, r))``.
    """
    Q, _ = np.linalg.qr(Jw)
    PX = X - Q @ (Q.T @ X)
    U, s, _ = np.linalg.svd(PX, full_matrices=False)
    keep = s > max(1e-8 * (s[0] if s.size else 0.0), 1e-10)
    return PX, U[:, keep]


def detection_threshold(alpha: float, k: int, df: int) -> float:
    """Critical value of the score statistic: ``chi2.isf(alpha / k, df)``.

    Args:
        alpha: family-wise false-alarm probability (0 < alpha < 1).
        k: candidates screened (>= 1).
        df: rank of the candidate's orthogonalised columns (>= 1).

    Example:
        >>> round(detection_threshold(0.05, 1, 1), 3)   # 1.96^2
        3.841
    """
    if not 0 < alpha < 1:
        raise ValueError(f"alpha: expected 0 < alpha < 1, got {alpha:g}")
    if k < 1 or df < 1:
        raise ValueError(f"k, df: expected integers >= 1, got k={k}, df={df}")
    return float(stats.chi2.isf(alpha / k, df))


def noncentrality_for_power(threshold: float, df: int, power: float = DEFAULT_POWER) -> float:
    """The noncentrality ``lambda`` with ``ncx2.sf(threshold, df, lambda) = power``.

    Example:
        >>> lam = noncentrality_for_power(detection_threshold(0.05, 1, 1), 1, 0.8)
        >>> round(lam ** 0.5, 3)        # 1.96 + 0.8416 for one dof
        2.802
    """
    if not 0 < power < 1:
        raise ValueError(f"power: expected 0 < power < 1, got {power:g}")
    if stats.chi2.sf(threshold, df) >= power:
        return 0.0
    f = lambda lam: float(stats.ncx2.sf(threshold, df, lam)) - power
    hi = threshold + 10.0
    while f(hi) < 0:
        hi *= 2.0
    return float(optimize.brentq(f, 0.0, hi, xtol=1e-10, rtol=1e-12))


class EffectGeometry:
    """The detection geometry of one candidate effect at one fit.

    Args:
        problem: :class:`inference.workflows.diagnose.fit.WhitenedProblem`.
        fit: the fit the effect is missing from (the base fit, or the nominal linearisation).
        name: the candidate effect.

    Attributes:
        PX: (n, d) orthogonalised whitened columns (scaled parameters); ``df`` their rank.
    """

    def __init__(self, problem, fit, name: str):
        self.problem, self.fit, self.name = problem, fit, name
        self.effect = get_effect(name)
        self.X = problem.candidate_columns(fit, name)
        self.PX, self.U = orthogonal_basis(fit.Jw, self.X)
        self.df = int(self.U.shape[1])
        self.scales = np.asarray(self.effect.scales, dtype=float)
        self.thrust_rows = [i for i, n in enumerate(fit.names) if is_thrust(n)]

    def noncentrality(self, strength) -> float:
        """``|P X theta|^2`` for ``strength`` in the effect's natural units (d,)."""
        th = np.asarray(strength, float).reshape(-1) / self.scales
        v = self.PX @ th
        return float(v @ v)

    def beyond(self, alias: "EffectGeometry") -> "EffectGeometry":
        """This effect's geometry in a model that already has ``alias`` (its columns added to
        the fit's span): the test that tells the two apart."""
        g = object.__new__(EffectGeometry)
        g.__dict__.update(self.__dict__)
        g.PX, g.U = orthogonal_basis(np.hstack([self.fit.Jw, alias.X]), self.X)
        g.df = int(g.U.shape[1])
        return g

    def minimum_detectable(self, direction, lam_star: float) -> float:
        """Smallest multiple ``s`` of ``direction`` (natural units, any length) with
        noncentrality ``lam_star``; ``inf`` when the direction is not observable."""
        lam1 = self.noncentrality(direction)
        return float(np.sqrt(lam_star / lam1)) if lam1 > 1e-20 * max(lam_star, 1.0) else float("inf")

    def mds_along(self, direction, k: int, alpha: float, power: float = DEFAULT_POWER) -> float:
        """The minimum detectable multiple of ``direction`` (natural units) screened among ``k``
        candidates at family-wise level ``alpha`` (``inf``: not observable)."""
        return self.minimum_detectable(direction, _lam_star(self, k, alpha, power)) if self.df else float("inf")

    def signature(self, strength) -> np.ndarray:
        """Whitened augmented signature of the effect at ``strength`` (natural units): ``X
        theta``, or for a nonlinear effect the model's difference (one evaluation)."""
        th = np.asarray(strength, float).reshape(-1)
        if self.effect.linear:
            return self.X @ (th / self.scales)
        pb, fit = self.problem, self.fit
        theta = fit.theta.copy()
        theta[pb.theta_slices[self.name]] += th
        dy = measurement_vector(pb.evaluate(fit.psi, theta)[0]) - (pb.y - fit.residual_m)
        rows, L = pb.whitener(np.arange(pb.m))
        w = scipy.linalg.solve_triangular(L, dy[rows], lower=True)
        return np.concatenate([w, np.zeros(fit.Jw.shape[0] - w.size)])

    def thrust_bias(self, strength) -> list[dict]:
        """Per thrust segment: the base estimate's shift (um/s^2) and shift/sigma when the
        effect is present at ``strength`` (natural units) but not modelled."""
        fit = self.fit
        d = np.linalg.lstsq(fit.Jw, self.signature(strength), rcond=None)[0]
        out = []
        for i in self.thrust_rows:
            q = fit.names[i]
            b = float(d[i] * fit.scales[i])
            out.append({"segment": q, "bias_um_s2": b, "bias_over_sigma": b / fit.sigma(q)})
        return out


def _lam_star(g: EffectGeometry, k: int, alpha: float, power: float) -> float:
    return noncentrality_for_power(detection_threshold(alpha, k, g.df), g.df, power)


def minimum_detectable_along(problem, fit, name: str, direction, k: int, alpha: float,
                             power: float = DEFAULT_POWER) -> float:
    """The minimum detectable multiple of ``direction`` (natural units) for effect ``name``
    screened among ``k`` candidates at family-wise level ``alpha`` (``inf``: not observable)."""
    return EffectGeometry(problem, fit, name).mds_along(direction, k, alpha, power)


def nearest_alias(g: EffectGeometry, others: dict) -> tuple[str | None, float]:
    """The named candidate (of ``others``: name -> geometry) most correlated with ``g``
    (``empirical_1cpr``, reported as unexplained, correlates with every arc-wide effect and
    loses every tie to a named one, so it is nobody's alias)."""
    best, rho = None, 0.0
    for n, o in others.items():
        if n != g.name and o.df and o.effect.reported_as == "named":
            r = canonical_correlation(g.U, o.U)
            if r > rho:
                best, rho = n, r
    return best, rho


def separable_along(problem, fit, name: str, alias: str, direction, k: int, alpha: float,
                    power: float = DEFAULT_POWER) -> float:
    """The multiple of ``direction`` (natural units) at which effect ``name`` is detected,
    with probability ``power``, in a model that already has ``alias`` (module docstring; ``inf``:
    the alias absorbs that direction)."""
    return EffectGeometry(problem, fit, name).beyond(EffectGeometry(problem, fit, alias)).mds_along(
        direction, k, alpha, power)


def detectability(problem, fit, candidates, alpha: float, power: float = DEFAULT_POWER) -> list[dict]:
    """The minimum detectable strength of every candidate, one parameter at a time.

    Args:
        problem: :class:`inference.workflows.diagnose.fit.WhitenedProblem`.
        fit: the fit without the candidates (base fit or nominal linearisation).
        candidates: effect names screened together (their number ``k`` sets the threshold).
        alpha: family-wise false-alarm probability of the screening.
        power: detection probability (default 0.8).

    Returns:
        One dict per candidate: ``name, df, threshold, noncentrality`` (``lambda*``),
        ``alias`` and ``alias_correlation`` (the most correlated other candidate, module
        docstring; ``None`` when none is observable) and ``parameters``: per parameter ``name,
        unit, mds`` (natural units, ``None`` when not observable), ``separable_mds`` (the
        strength told apart from the alias, ``None`` when it never is), ``thrust_bias`` (per
        segment ``bias_um_s2, bias_over_sigma`` at the minimum detectable strength) and
        ``max_thrust_bias_over_sigma``.
    """
    k = len(candidates)
    geoms = {name: EffectGeometry(problem, fit, name) for name in candidates}
    out = []
    for name in candidates:
        g = geoms[name]
        alias, rho = nearest_alias(g, geoms)
        entry = {"name": name, "df": g.df, "threshold": None, "noncentrality": None, "alias": alias,
                 "alias_correlation": rho if alias else None, "parameters": []}
        sep = g.beyond(geoms[alias]) if g.df and alias else None
        lam_sep = _lam_star(sep, k, alpha, power) if sep is not None and sep.df else None
        if g.df:
            c = detection_threshold(alpha, k, g.df)
            lam = noncentrality_for_power(c, g.df, power)
            entry.update(threshold=c, noncentrality=lam)
        for j, p in enumerate(g.effect.parameter_set()):
            e = np.zeros(g.scales.size)
            e[j] = 1.0
            mds = g.minimum_detectable(e, entry["noncentrality"]) if g.df else float("inf")
            row = {"name": p.name, "unit": p.unit, "mds": None, "separable_mds": None, "thrust_bias": [],
                   "max_thrust_bias_over_sigma": None}
            if np.isfinite(mds):
                tb = g.thrust_bias(mds * e)
                ms = sep.minimum_detectable(e, lam_sep) if lam_sep is not None else float("inf")
                row.update(mds=mds, separable_mds=ms if np.isfinite(ms) else None, thrust_bias=tb,
                           max_thrust_bias_over_sigma=max((abs(t["bias_over_sigma"]) for t in tb), default=0.0))
            entry["parameters"].append(row)
        out.append(entry)
    return out
