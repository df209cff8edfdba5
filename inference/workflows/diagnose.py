"""Find the missing effect: fit the base model, measure the gap, screen the candidate
effects, confirm, add, repeat (``thrust-oed diagnose``).

**Metric.**  Residuals ``y - f(psi, theta)`` (seed 000 Eq. 5, Eq. 3 order) are whitened with
the Cholesky factor of ``R = sigma^2 I + J_n Sigma_n J_n^T`` (measurement noise plus the
modelling error implied by the Gaussian-process noise of Eq. 9/10,
:meth:`inference.dynamics.linearization.Linearization.noise_covariance`), taken in time-major order
so that the whitened series are sequential innovations.  R is evaluated once, at the base
fit, and held for every refit (it depends on the trajectory only through the transition
matrices).  The scenario's priors (:func:`inference.estimation.priors.prior_spec`, uniform ones by
their mean and standard deviation) enter as weak Gaussian pseudo-observations.

**Fit.**  Damped Gauss-Newton (Levenberg-Marquardt with Marquardt scaling) in scaled
parameters (psi by the prior sigmas, effect parameters by their registry scales).

**Gap.**  chi^2 = sum of squared whitened data residuals, dof = 3m - (number of estimated
parameters), the two-sided acceptance interval ``chi2.ppf([alpha/2, 1 - alpha/2], dof) / dof``;
a value *below* the interval means the modelling-error covariance is conservative, not that
something is missing, so the gap is "closed" when chi^2/dof <= the upper bound.  Whiteness:
Ljung-Box on the whitened innovation series.

**Screening.**  For each candidate not yet in the model, the score (Lagrange-multiplier)
statistic of its parameters at zero, ``LM = z^T P X (X^T P X)^+ X^T P z`` with z the
whitened augmented residual, X the candidate's whitened sensitivity columns and P the
projector orthogonal to the estimated parameters' columns; ``LM ~ chi^2(rank)`` under the
null.  p-values are Holm-corrected over the candidates of the step.

**Confirmation.**  Each Holm-significant candidate (at most ``max_confirm``, by statistic)
is refitted with everything else; it is accepted when (1) the likelihood ratio
``LR = cost_before - cost_after`` is significant (``chi2.sf(LR, df) < alpha``) and BIC
improves (``LR > df ln n``), (2) every estimate is plausible (within its bounds, or the
bound within 2 sigma), (3) no estimate correlates with an already accepted effect
parameter beyond ``max_correlation``, and (4) it improves the prediction of the held-out
last ``holdout_fraction`` of the arc (both models refitted on the rest).  Among accepted
candidates the one with the largest BIC gain is added; others within ``ambiguity_margin``
of it whose orthogonalised columns have a canonical correlation above ``max_correlation``
with it are reported as ambiguous together, with the observation that would separate them.
A named effect is preferred to ``empirical_1cpr`` when ambiguous (which is reported as
"unexplained", never as a named effect).

**Loop.**  Stop when the gap is closed and no candidate is significant, when nothing passes
confirmation, or after ``max_steps`` additions.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from scipy import stats

from inference.dynamics.effects import EFFECT_NAMES, check_effect_names, get_effect
from inference.dynamics.linearization import Linearization
from inference.estimation.linearized import damped_gauss_newton
from oed.measurements import measurement_vector
from oed.parameters import thrust_name

__all__ = ["Fit", "DiagnosisSettings", "Diagnosis", "diagnose", "holm", "ljung_box"]


def holm(p_values) -> np.ndarray:
    """Holm step-down adjusted p-values (family-wise error control)."""
    p = np.asarray(p_values, dtype=float)
    n = p.size
    if n == 0:
        return p
    order = np.argsort(p)
    adj = np.empty(n)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (n - rank) * p[i]))
        adj[i] = running
    return adj


def ljung_box(x, lags: int) -> tuple[float, float]:
    """Ljung-Box Q statistic and p-value (chi^2 with ``lags`` dof) of a series."""
    x = np.asarray(x, dtype=float).reshape(-1)
    n = x.size
    lags = int(max(1, min(lags, n - 2)))
    x = x - x.mean()
    d = np.dot(x, x)
    if d == 0:
        return 0.0, 1.0
    rho = np.array([np.dot(x[k:], x[:-k]) / d for k in range(1, lags + 1)])
    Q = n * (n + 2) * np.sum(rho**2 / (n - np.arange(1, lags + 1)))
    return float(Q), float(stats.chi2.sf(Q, lags))


@dataclass
class DiagnosisSettings:
    """Tuning of the workflow (defaults documented in the module docstring)."""

    alpha: float = 0.01
    max_steps: int = 4
    max_confirm: int = 4
    max_correlation: float = 0.9
    holdout_fraction: float = 0.25
    ambiguity_margin: float = 0.1
    max_iter: int = 30
    candidates: tuple[str, ...] | None = None  # None: every registered effect, except
    # gravity_harmonics when the GP modelling error is on (the GP already represents the
    # truncated field, seed 000 Section 5: testing it again counts it twice; measured: it
    # is "found" in 27 % of 6-h arcs with nothing hidden when screened)

    def __post_init__(self):
        if not 0 < self.alpha < 1:
            raise ValueError(f"alpha: expected 0 < alpha < 1, got {self.alpha}")
        if not 0 < self.holdout_fraction < 0.9:
            raise ValueError(f"holdout_fraction: expected 0 < f < 0.9, got {self.holdout_fraction}")
        if not 0 < self.max_correlation <= 1:
            raise ValueError(f"max_correlation: expected 0 < rho <= 1, got {self.max_correlation}")
        if self.candidates is not None:
            self.candidates = check_effect_names(self.candidates)


@dataclass
class Fit:
    """A converged fit.  ``params`` are the estimated parameters (natural units) named
    ``names``; ``cov`` their covariance; ``cost`` the total whitened sum of squares
    (data + prior), ``chi2`` its data part; ``z`` / ``Jw`` the whitened augmented residual
    and Jacobian (scaled columns) at the solution."""

    active: tuple[str, ...]
    psi: np.ndarray
    theta: np.ndarray  # all registered effect parameters (zeros for inactive)
    names: list[str]
    params: np.ndarray
    cov: np.ndarray
    cost: float
    chi2: float
    n_data: int
    dof: int
    iterations: int
    converged: bool
    residual_m: np.ndarray  # (3m,) Eq. 3 order (all rows)
    z: np.ndarray = field(repr=False, default=None)
    Jw: np.ndarray = field(repr=False, default=None)
    scales: np.ndarray = field(repr=False, default=None)

    @property
    def chi2_dof(self) -> float:
        return self.chi2 / max(self.dof, 1)

    def sigma(self, name: str) -> float:
        i = self.names.index(name)
        return float(math.sqrt(max(self.cov[i, i], 0.0)))

    def value(self, name: str) -> float:
        return float(self.params[self.names.index(name)])


class Diagnosis:
    """The workflow on one set of measurements (see the module docstring).

    Args:
        scenario: the scenario (epoch, segments, priors, GP kernels, sigma).
        times_s: (m,) measurement times, s.
        positions_m: (m, 3) measured GCRF positions, m.
        settings: :class:`DiagnosisSettings`.
        degree, step_s: model gravity degree and integration step (defaults: scenario / forward model).
        true_thrust_um_s2: optional true thrust per segment (for bias/sigma in the report).
    """

    def __init__(self, scenario, times_s, positions_m, settings: DiagnosisSettings | None = None, *,
                 degree=None, step_s=None, true_thrust_um_s2=None, verbose: bool = False):
        from inference.estimation.priors import prior_spec

        self.scenario = scenario
        self.settings = settings or DiagnosisSettings()
        if self.settings.candidates is None:
            import dataclasses

            cands = tuple(n for n in EFFECT_NAMES
                          if not (n == "gravity_harmonics" and scenario.inference.process_noise))
            self.settings = dataclasses.replace(self.settings, candidates=cands)
        t = np.asarray(times_s, dtype=float).reshape(-1)
        P = np.asarray(positions_m, dtype=float)
        if P.shape != (t.size, 3):
            raise ValueError(f"positions_m: expected shape ({t.size}, 3), got {P.shape}")
        if t.size < 10:
            raise ValueError(f"times_s: the diagnosis needs at least 10 measurements, got {t.size}")
        if not np.all(np.isfinite(P)):
            raise ValueError("positions_m: expected finite values")
        self.times_s, self.positions_m = t, P
        self.m = t.size
        self.verbose = verbose
        self.lin = Linearization(scenario, t, effects=EFFECT_NAMES, degree=degree, step_s=step_s, verbose=verbose)
        self.y = measurement_vector(P)
        spec = prior_spec(scenario, t, P, names=self.lin.parameter_names)
        self.prior_mean = spec.center.copy()
        self.prior_sigma = spec.sigma.copy()
        self.psi_free = np.array([k != "fixed" for k in spec.kinds])
        self.psi_start = spec.center.copy()
        self.theta_slices = self.lin.theta_slices()
        self.true_thrust = None if true_thrust_um_s2 is None else np.asarray(true_thrust_um_s2, float).reshape(-1)
        self.n_evaluations = 0
        self._chol: dict = {}
        self.R = None

    # ------------------------------------------------------------------ helpers
    def _rows(self, time_idx) -> np.ndarray:
        """Time-major rows (3 i + axis) of measurements ``time_idx``; mapped to Eq. 3 rows."""
        ti = np.asarray(time_idx, dtype=int)
        return (np.arange(3)[None, :] * self.m + ti[:, None]).reshape(-1)

    def _whitener(self, time_idx):
        key = tuple(np.asarray(time_idx).tolist())
        if key not in self._chol:
            rows = self._rows(time_idx)
            self._chol[key] = (rows, scipy.linalg.cholesky(self.R[np.ix_(rows, rows)], lower=True))
        return self._chol[key]

    def _evaluate(self, psi, theta):
        self.n_evaluations += 1
        return self.lin.evaluate(psi, theta)

    def _param_layout(self, active):
        """(labels, scales, index into psi or theta) of the estimated parameters."""
        names, scales, where = [], [], []
        for j, n in enumerate(self.lin.parameter_names):
            if self.psi_free[j]:
                names.append(n)
                scales.append(self.prior_sigma[j])
                where.append(("psi", j))
        for e in active:
            eff = get_effect(e)
            sl = self.theta_slices[e]
            for k, (pn, sc) in enumerate(zip(eff.parameters, eff.scales)):
                names.append(f"{e}.{pn}")
                scales.append(sc)
                where.append(("theta", sl.start + k))
        return names, np.asarray(scales, float), where

    # ------------------------------------------------------------------ fitting
    def fit(self, active=(), psi0=None, theta0=None, time_idx=None) -> Fit:
        """Damped Gauss-Newton fit of psi and the parameters of the ``active`` effects.

        Args:
            active: effect names estimated along with psi (others stay at zero).
            psi0, theta0: start (default: the prior centre and zeros).
            time_idx: measurements used (default all), e.g. the training part of the arc.
        """
        active = check_effect_names(active)
        if self.R is None:
            raise RuntimeError("call base_fit() first: the whitening covariance is set there")
        time_idx = np.arange(self.m) if time_idx is None else np.asarray(time_idx, int)
        rows, L = self._whitener(time_idx)
        names, scales, where = self._param_layout(active)
        psi = (self.psi_start if psi0 is None else np.asarray(psi0, float)).copy()
        theta = np.zeros(self.lin.n_theta) if theta0 is None else np.asarray(theta0, float).copy()
        for e in self.settings.candidates + tuple(EFFECT_NAMES):
            if e not in active:
                theta[self.theta_slices[e]] = 0.0
        free_psi = np.nonzero(self.psi_free)[0]

        def assemble(x):
            psi, theta = x
            pos, Jp, Jt = self._evaluate(psi, theta)
            r = self.y - measurement_vector(pos)
            cols = [Jp[:, j] if kind == "psi" else Jt[:, j] for kind, j in where]
            J = np.stack(cols, axis=1) * scales[None, :]
            zw = scipy.linalg.solve_triangular(L, r[rows], lower=True)
            Jw = scipy.linalg.solve_triangular(L, J[rows], lower=True)
            zp = (self.prior_mean[free_psi] - psi[free_psi]) / self.prior_sigma[free_psi]
            Jpr = np.zeros((free_psi.size, len(names)))
            Jpr[np.arange(free_psi.size), np.arange(free_psi.size)] = scales[:free_psi.size] / self.prior_sigma[free_psi]
            z = np.concatenate([zw, zp])
            Ja = np.vstack([Jw, Jpr])
            return z, Ja, float(z @ z), (r, float(zw @ zw))

        def apply(x, delta):
            psi, theta = x[0].copy(), x[1].copy()
            for (kind, j), d, sc in zip(where, delta, scales):
                if kind == "psi":
                    psi[j] += d * sc
                else:
                    theta[j] += d * sc
            return psi, theta

        gn = damped_gauss_newton(assemble, apply, (psi, theta), max_iter=self.settings.max_iter)
        (psi, theta), z, Ja, cost, (r, chi2) = gn.x, gn.z, gn.Ja, gn.cost, gn.extra
        it, converged = gn.iterations, gn.converged
        Hs = Ja.T @ Ja
        cov_s = np.linalg.pinv(Hs, rcond=1e-12)
        cov = cov_s * scales[:, None] * scales[None, :]
        params = np.array([psi[j] if kind == "psi" else theta[j] for kind, j in where])
        n_data = rows.size
        return Fit(active, psi, theta, names, params, cov, cost, chi2, n_data, n_data - len(names), it, converged,
                   r, z, Ja, scales)

    def base_fit(self) -> Fit:
        """Fit psi with R from the start point, recompute R at the fit and refit."""
        psi = self.psi_start.copy()
        self.R = self.lin.noise_covariance(psi)
        self._chol.clear()
        f = self.fit((), psi)
        self.R = self.lin.noise_covariance(f.psi)
        self._chol.clear()
        return self.fit((), f.psi)

    # ------------------------------------------------------------------ gap
    def gap_bounds(self, dof: int) -> tuple[float, float]:
        a = self.settings.alpha
        return float(stats.chi2.ppf(a / 2, dof) / dof), float(stats.chi2.ppf(1 - a / 2, dof) / dof)

    def gap(self, fit: Fit) -> dict:
        lo, hi = self.gap_bounds(fit.dof)
        zw = fit.z[:fit.n_data]
        Q, p = ljung_box(zw, min(20, zw.size // 5))
        return {"chi2": fit.chi2, "dof": fit.dof, "chi2_dof": fit.chi2_dof, "bounds": [lo, hi],
                "closed": fit.chi2_dof <= hi, "ljung_box_Q": Q, "ljung_box_p": p}

    def residuals_rsw(self, fit: Fit) -> np.ndarray:
        """(m, 3) residuals (measured - model) in R, S, W of the fitted trajectory, m."""
        from oed.frames import inertial_to_rsw

        X = self.lin.trajectory(fit.psi, fit.theta)[self.lin.grid.measurement_index]
        res = fit.residual_m.reshape(3, self.m).T
        return inertial_to_rsw(X[:, :3], X[:, 3:], res)

    # ------------------------------------------------------------------ screening
    def _candidate_columns(self, fit: Fit, name: str) -> np.ndarray:
        """Whitened, scaled sensitivity columns of ``name`` at ``fit`` (augmented rows)."""
        _, _, Jt = self._evaluate(fit.psi, fit.theta)
        rows, L = self._whitener(np.arange(self.m))
        eff = get_effect(name)
        sl = self.theta_slices[name]
        X = Jt[:, sl] * np.asarray(eff.scales)[None, :]
        Xw = scipy.linalg.solve_triangular(L, X[rows], lower=True)
        return np.vstack([Xw, np.zeros((fit.Jw.shape[0] - Xw.shape[0], Xw.shape[1]))])

    def _orthogonal(self, fit: Fit, X: np.ndarray) -> np.ndarray:
        Q, _ = np.linalg.qr(fit.Jw)
        return X - Q @ (Q.T @ X)

    def screen(self, fit: Fit, candidates) -> list[dict]:
        out = []
        for name in candidates:
            X = self._orthogonal(fit, self._candidate_columns(fit, name))
            U, s, _ = np.linalg.svd(X, full_matrices=False)
            keep = s > max(1e-8 * (s[0] if s.size else 0.0), 1e-10)
            r = int(keep.sum())
            if r == 0:
                out.append({"name": name, "statistic": 0.0, "df": 0, "p_value": 1.0, "observable": False})
                continue
            u = U[:, keep].T @ fit.z
            lm = float(u @ u)
            out.append({"name": name, "statistic": lm, "df": r, "p_value": float(stats.chi2.sf(lm, r)),
                        "observable": True, "_basis": U[:, keep]})
        adj = holm([c["p_value"] for c in out])
        for c, a in zip(out, adj):
            c["p_holm"] = float(a)
            c["significant"] = bool(a < self.settings.alpha and c["observable"])
        return out

    # ------------------------------------------------------------------ confirmation
    def _plausible(self, f: Fit, name: str) -> bool:
        eff = get_effect(name)
        for pn, (lo, hi) in zip(eff.parameters, eff.bounds):
            q = f"{name}.{pn}"
            v, s = f.value(q), f.sigma(q)
            if not (lo - 2 * s <= v <= hi + 2 * s):
                return False
        return True

    def _max_corr(self, f: Fit, name: str, others) -> float:
        sd = np.sqrt(np.maximum(np.diag(f.cov), 1e-300))
        C = f.cov / sd[:, None] / sd[None, :]
        mine = [i for i, n in enumerate(f.names) if n.startswith(name + ".")]
        theirs = [i for i, n in enumerate(f.names) if any(n.startswith(o + ".") for o in others)]
        if not mine or not theirs:
            return 0.0
        return float(np.max(np.abs(C[np.ix_(mine, theirs)])))

    def _holdout_chi2(self, f_train: Fit, test_idx) -> float:
        rows, L = self._whitener(test_idx)
        pos, _, _ = self._evaluate(f_train.psi, f_train.theta)
        r = (self.y - measurement_vector(pos))[rows]
        w = scipy.linalg.solve_triangular(L, r, lower=True)
        return float(w @ w)

    def confirm(self, fit: Fit, cand: dict, train_base: Fit, train_idx, test_idx) -> tuple[dict, Fit]:
        name = cand["name"]
        active = fit.active + (name,)
        f = self.fit(active, fit.psi, fit.theta)
        df = len(f.names) - len(fit.names)
        LR = fit.cost - f.cost
        n = fit.n_data
        p_lr = float(stats.chi2.sf(max(LR, 0.0), df))
        dbic = LR - df * math.log(n)
        plausible = self._plausible(f, name)
        accepted_effects = [e for e in fit.active]
        corr = self._max_corr(f, name, accepted_effects)
        ft = self.fit(active, f.psi, f.theta, time_idx=train_idx)
        ho_base = self._holdout_chi2(train_base, test_idx)
        ho_new = self._holdout_chi2(ft, test_idx)
        checks = {
            "significant": p_lr < self.settings.alpha and dbic > 0,
            "plausible": plausible,
            "uncorrelated": corr < self.settings.max_correlation,
            "predicts_better": ho_new < ho_base,
        }
        est = {q: {"value": f.value(q), "sigma": f.sigma(q)} for q in f.names if q.startswith(name + ".")}
        res = {"likelihood_ratio": LR, "df": df, "p_lr": p_lr, "delta_bic": dbic, "max_corr_accepted": corr,
               "holdout_chi2_before": ho_base, "holdout_chi2_after": ho_new, "checks": checks,
               "estimate": est, "chi2_dof_after": f.chi2_dof, "passed": all(checks.values())}
        return res, f

    # ------------------------------------------------------------------ the loop
    def thrust_summary(self, fit: Fit) -> dict:
        out = {}
        for k in range(self.lin.n_segments):
            q = thrust_name(k)
            d = {"value_um_s2": fit.value(q), "sigma_um_s2": fit.sigma(q)}
            if self.true_thrust is not None:
                d["true_um_s2"] = float(self.true_thrust[k])
                d["bias_over_sigma"] = (d["value_um_s2"] - d["true_um_s2"]) / d["sigma_um_s2"]
            out[q] = d
        return out

    def run(self) -> dict:
        t_start = time.perf_counter()
        st = self.settings
        base = self.base_fit()
        fits = [base]
        current = base
        gaps = [self.gap(base)]
        steps = []
        named, unexplained, ambiguous = [], [], []
        split = self.times_s[0] + (1.0 - st.holdout_fraction) * (self.times_s[-1] - self.times_s[0])
        train_idx = np.nonzero(self.times_s <= split)[0]
        test_idx = np.nonzero(self.times_s > split)[0]
        for step in range(st.max_steps + 1):
            pool = [c for c in st.candidates if c not in current.active]
            if not pool:
                break
            scr = self.screen(current, pool)
            entry = {"step": step, "model": list(current.active), "chi2_dof": current.chi2_dof, "candidates": []}
            steps.append(entry)
            gap_closed = gaps[-1]["closed"]
            shortlist = sorted([c for c in scr if c["significant"]], key=lambda c: -c["statistic"])[:st.max_confirm]
            for c in scr:
                c["verdict"] = "significant" if c["significant"] else ("not observable" if not c["observable"]
                                                                        else "not significant")
            if (gap_closed and not shortlist) or not shortlist or step == st.max_steps:
                entry["candidates"] = [_public(c) for c in scr]
                entry["stop"] = ("gap closed, nothing significant" if gap_closed and not shortlist else
                                 "nothing significant" if not shortlist else "max_steps reached")
                break
            train_base = self.fit(current.active, current.psi, current.theta, time_idx=train_idx)
            results = {}
            for c in shortlist:
                res, f = self.confirm(current, c, train_base, train_idx, test_idx)
                c["confirmation"] = res
                c["verdict"] = "passed" if res["passed"] else "rejected (" + ", ".join(
                    k for k, v in res["checks"].items() if not v) + ")"
                results[c["name"]] = (res, f, c)
            passed = sorted([v for v in results.values() if v[0]["passed"]], key=lambda v: -v[0]["delta_bic"])
            if not passed:
                entry["candidates"] = [_public(c) for c in scr]
                entry["stop"] = "nothing passed confirmation"
                break
            best = passed[0]
            group = [best]
            for other in passed[1:]:
                close = best[0]["delta_bic"] - other[0]["delta_bic"] <= st.ambiguity_margin * abs(best[0]["delta_bic"])
                if close and _canonical_corr(best[2]["_basis"], other[2]["_basis"]) > st.max_correlation:
                    group.append(other)
            chosen = best
            if get_effect(best[2]["name"]).reported_as == "unexplained":
                named_alt = [g for g in group if get_effect(g[2]["name"]).reported_as == "named"]
                if named_alt:
                    chosen = named_alt[0]
            if len(group) > 1:
                names = [g[2]["name"] for g in group]
                ambiguous.append({"step": step, "names": names,
                                  "separated_by": "; ".join(sorted({get_effect(n).separated_by for n in names}))})
            for g in group:
                g[2]["verdict"] = "added" if g is chosen else ("ambiguous with " + chosen[2]["name"])
            entry["candidates"] = [_public(c) for c in scr]
            entry["added"] = chosen[2]["name"]
            name = chosen[2]["name"]
            (unexplained if get_effect(name).reported_as == "unexplained" else named).append(name)
            current = chosen[1]
            fits.append(current)
            gaps.append(self.gap(current))
        self.fits = fits
        out = {
            "scenario": self.scenario.name,
            "measurements": int(self.m),
            "model": {"gravity_degree": self.lin.degree, "step_s": self.lin.step_max_s,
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
            "evaluations": self.n_evaluations,
            "runtime_s": time.perf_counter() - t_start,
        }
        return out


def _public(c: dict) -> dict:
    return {k: v for k, v in c.items() if not k.startswith("_")}


def _canonical_corr(U1: np.ndarray, U2: np.ndarray) -> float:
    """Largest canonical correlation between two orthonormal column bases."""
    s = np.linalg.svd(U1.T @ U2, compute_uv=False)
    return float(s[0]) if s.size else 0.0


def diagnose(scenario, times_s, positions_m, out_dir=None, *, settings: DiagnosisSettings | None = None,
             degree=None, step_s=None, true_thrust_um_s2=None, figures: bool = True, verbose: bool = False):
    """Run the whole workflow; write ``diagnosis.json``, ``report.md`` and figures to
    ``out_dir`` when given.  Returns ``(result dict, Diagnosis)``."""
    d = Diagnosis(scenario, times_s, positions_m, settings, degree=degree, step_s=step_s,
                  true_thrust_um_s2=true_thrust_um_s2, verbose=verbose)
    result = d.run()
    if out_dir is not None:
        from inference.workflows.diagnose_report import write_outputs

        write_outputs(d, result, out_dir, figures=figures)
    return result, d
