"""The whitened least-squares problem of ``thrust-oed diagnose``: fit the base parameters
psi (seed 000 Eq. 4) and the parameters of chosen candidate effects to one set of
measured positions.

**Metric.**  Residuals ``y - f(psi, theta)`` (seed 000 Eq. 5, Eq. 3 order) are whitened with
the Cholesky factor of ``R = R_meas + J_n Sigma_n J_n^T`` (measurement noise, ``sigma^2 I`` or
the data's per-fix covariances (:func:`oed.measurements.measurement_covariance`), plus the
modelling error implied by the Gaussian-process noise of Eqs. 9-10,
:meth:`inference.dynamics.linearization.Linearization.noise_covariance`), taken in time-major
order so that the whitened series are sequential innovations.  R is evaluated at the base
fit and held for every refit (it depends on the trajectory only through the transition
matrices).  The scenario's priors (:func:`inference.estimation.priors.prior_spec`, uniform
ones by their mean and standard deviation) enter as weak Gaussian pseudo-observations.

**Fit.**  Damped Gauss-Newton (Levenberg-Marquardt with Marquardt scaling) in scaled
parameters (psi by the prior sigmas, effect parameters by their registry scales).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from inference.dynamics.effects import EFFECT_NAMES, check_effect_names, get_effect
from inference.dynamics.linearization import Linearization
from inference.estimation.gauss_newton import damped_gauss_newton
from inference.estimation.priors import prior_spec
from oed.frames import inertial_to_rsw
from oed.measurements import measurement_covariance, measurement_vector

__all__ = ["Fit", "WhitenedProblem"]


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
        """1-sigma of parameter ``name`` (its unit)."""
        i = self.names.index(name)
        return float(math.sqrt(max(self.cov[i, i], 0.0)))

    def value(self, name: str) -> float:
        """Estimate of parameter ``name`` (its unit)."""
        return float(self.params[self.names.index(name)])


class WhitenedProblem:
    """Measurements, model and metric of one diagnosis (see the module docstring).

    Args:
        scenario: the scenario (epoch, segments, priors, GP kernels, sigma).
        times_s: (m,) measurement times, s (validated by the caller).
        positions_m: (m, 3) measured GCRF positions, m (validated by the caller).
        covariance_m2: optional (m, 3, 3) per-fix GCRF noise covariances, m^2 (NaN: the
            scenario's ``sigma_m``).
        degree, step_s: model gravity degree and integration step (defaults: scenario /
            forward model).
        max_iter: Gauss-Newton iteration limit of every fit.
    """

    def __init__(self, scenario, times_s, positions_m, *, covariance_m2=None, degree=None, step_s=None,
                 max_iter: int = 30, verbose: bool = False):
        self.scenario = scenario
        self.times_s, self.positions_m = times_s, positions_m
        self.m = times_s.size
        self.max_iter = max_iter
        self.lin = Linearization(scenario, times_s, effects=EFFECT_NAMES, degree=degree, step_s=step_s,
                                 verbose=verbose)
        self.y = measurement_vector(positions_m)
        cov = np.full((self.m, 3, 3), np.nan) if covariance_m2 is None else np.asarray(covariance_m2, float)
        self.R_meas = measurement_covariance(cov, scenario.measurements.sigma_m)
        spec = prior_spec(scenario, times_s, positions_m, names=self.lin.parameter_names)
        self.prior_mean = spec.center.copy()
        self.prior_sigma = spec.sigma.copy()
        self.psi_free = np.array([k != "fixed" for k in spec.kinds])
        self.psi_start = spec.center.copy()
        self.theta_slices = self.lin.theta_slices()
        self.n_evaluations = 0
        self._chol: dict = {}
        self.R = None

    # ------------------------------------------------------------------ helpers
    def _rows(self, time_idx) -> np.ndarray:
        """Time-major rows (3 i + axis) of measurements ``time_idx``; mapped to Eq. 3 rows."""
        ti = np.asarray(time_idx, dtype=int)
        return (np.arange(3)[None, :] * self.m + ti[:, None]).reshape(-1)

    def whitener(self, time_idx):
        """``(rows, L)``: the Eq. 3 rows of measurements ``time_idx`` (time-major) and the
        lower Cholesky factor of R restricted to them (cached)."""
        key = tuple(np.asarray(time_idx).tolist())
        if key not in self._chol:
            rows = self._rows(time_idx)
            self._chol[key] = (rows, scipy.linalg.cholesky(self.R[np.ix_(rows, rows)], lower=True))
        return self._chol[key]

    def evaluate(self, psi, theta):
        """Positions and Jacobians of the model (counted in :attr:`n_evaluations`)."""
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
            for k, (qn, sc) in enumerate(zip(eff.parameter_set().names, eff.scales)):
                names.append(qn)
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

        Returns:
            :class:`Fit`.
        """
        active = check_effect_names(active)
        if self.R is None:
            raise RuntimeError("call base_fit() first: the whitening covariance is set there")
        time_idx = np.arange(self.m) if time_idx is None else np.asarray(time_idx, int)
        rows, L = self.whitener(time_idx)
        names, scales, where = self._param_layout(active)
        psi = (self.psi_start if psi0 is None else np.asarray(psi0, float)).copy()
        theta = np.zeros(self.lin.n_theta) if theta0 is None else np.asarray(theta0, float).copy()
        for e in EFFECT_NAMES:
            if e not in active:
                theta[self.theta_slices[e]] = 0.0
        free_psi = np.nonzero(self.psi_free)[0]

        def assemble(x):
            psi, theta = x
            pos, Jp, Jt = self.evaluate(psi, theta)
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

        gn = damped_gauss_newton(assemble, apply, (psi, theta), max_iter=self.max_iter)
        (psi, theta), z, Ja, cost, (r, chi2) = gn.x, gn.z, gn.Ja, gn.cost, gn.extra
        Hs = Ja.T @ Ja
        cov_s = np.linalg.pinv(Hs, rcond=1e-12)
        cov = cov_s * scales[:, None] * scales[None, :]
        params = np.array([psi[j] if kind == "psi" else theta[j] for kind, j in where])
        n_data = rows.size
        return Fit(active, psi, theta, names, params, cov, cost, chi2, n_data, n_data - len(names), gn.iterations,
                   gn.converged, r, z, Ja, scales)

    def base_fit(self) -> Fit:
        """Fit psi with R from the start point, recompute R at the fit and refit."""
        psi = self.psi_start.copy()
        self.R = self.R_meas + self.lin.noise_covariance(psi, include_measurement=False)
        self._chol.clear()
        f = self.fit((), psi)
        self.R = self.R_meas + self.lin.noise_covariance(f.psi, include_measurement=False)
        self._chol.clear()
        return self.fit((), f.psi)

    # ------------------------------------------------------------------ residuals
    def residuals_rsw(self, fit: Fit) -> np.ndarray:
        """(m, 3) residuals (measured - model) in R, S, W of the fitted trajectory, m."""
        X = self.lin.trajectory(fit.psi, fit.theta)[self.lin.grid.measurement_index]
        res = fit.residual_m.reshape(3, self.m).T
        return inertial_to_rsw(X[:, :3], X[:, 3:], res)

    def candidate_columns(self, fit: Fit, name: str) -> np.ndarray:
        """Whitened, scaled sensitivity columns of effect ``name`` at ``fit`` (augmented
        rows: zeros on the prior pseudo-observations), ``(rows of fit.Jw, n parameters)``."""
        _, _, Jt = self.evaluate(fit.psi, fit.theta)
        rows, L = self.whitener(np.arange(self.m))
        eff = get_effect(name)
        sl = self.theta_slices[name]
        X = Jt[:, sl] * np.asarray(eff.scales)[None, :]
        Xw = scipy.linalg.solve_triangular(L, X[rows], lower=True)
        return np.vstack([Xw, np.zeros((fit.Jw.shape[0] - Xw.shape[0], Xw.shape[1]))])

    def holdout_chi2(self, fit: Fit, test_idx) -> float:
        """Whitened sum of squares of the prediction of ``fit`` at measurements ``test_idx``."""
        rows, L = self.whitener(test_idx)
        pos, _, _ = self.evaluate(fit.psi, fit.theta)
        r = (self.y - measurement_vector(pos))[rows]
        w = scipy.linalg.solve_triangular(L, r, lower=True)
        return float(w @ w)
