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
ones by their mean and standard deviation) enter as weak Gaussian pseudo-observations; the
position prior is the first fix, so it carries a measurement effect's offset as that fix
does (:meth:`WhitenedProblem.first_fix_prior_rows`).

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
        lin: the model, when already built for these times (default: built here).
    """

    def __init__(self, scenario, times_s, positions_m, *, covariance_m2=None, degree=None, step_s=None,
                 max_iter: int = 30, verbose: bool = False, lin: Linearization | None = None):
        self.scenario = scenario
        self.times_s, self.positions_m = times_s, positions_m
        self.m = times_s.size
        self.max_iter = max_iter
        self.lin = lin or Linearization(scenario, times_s, effects=EFFECT_NAMES, degree=degree, step_s=step_s,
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
        self._measurement_theta = {k for n, sl in self.theta_slices.items() if get_effect(n).kind == "measurement"
                                   for k in range(sl.start, sl.stop)}
        self.n_evaluations = 0
        self._chol: dict = {}
        self.R = None

    @classmethod
    def nominal(cls, scenario, times_s, drag_um_s2=None, **model):
        """The problem of noiseless measurements of the nominal trajectory (a plan, no data).

        The nominal psi is the scenario's initial state, the prior centre of the drag (or
        ``drag_um_s2``) and the scenario's true thrust (the prior centre where it gives none).

        Args:
            scenario, times_s: as for the constructor.
            drag_um_s2: the nominal drag, um/s^2 (default the prior centre): the
                ``drag_variation`` signature, a relative density change, scales with it.
            **model: options of :class:`inference.dynamics.linearization.Linearization`
                (``degree``, ``step_s``, ``method``, ``harmonics_degree``, ``verbose``).

        Returns:
            ``(problem, psi_nominal)``.
        """
        lin = Linearization(scenario, times_s, effects=EFFECT_NAMES, **model)
        psi = lin.nominal_psi()
        centre = prior_spec(scenario, times_s, lin.evaluate(psi)[0], names=lin.parameter_names).center
        psi[6] = centre[6] if drag_um_s2 is None else float(drag_um_s2)
        if not scenario.maneuver.true_acceleration_um_s2:
            psi[7:] = centre[7:]
        return cls(scenario, times_s, lin.evaluate(psi)[0], lin=lin), psi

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
    def fit(self, active=(), psi0=None, theta0=None, max_iter: int | None = None) -> Fit:
        """Damped Gauss-Newton fit of psi and the parameters of the ``active`` effects.

        Args:
            active: effect names estimated along with psi (others stay at zero).
            psi0, theta0: start (default: the prior centre and zeros).
            max_iter: iteration limit (default the problem's; 0: the linearisation at the start).

        Returns:
            :class:`Fit`.
        """
        active = check_effect_names(active)
        if self.R is None:
            raise RuntimeError("call base_fit() first: the whitening covariance is set there")
        rows, L = self.whitener(np.arange(self.m))
        names, scales, where = self._param_layout(active)
        psi = (self.psi_start if psi0 is None else np.asarray(psi0, float)).copy()
        theta = np.zeros(self.lin.n_theta) if theta0 is None else np.asarray(theta0, float).copy()
        for e in EFFECT_NAMES:
            if e not in active:
                theta[self.theta_slices[e]] = 0.0
        free_psi = np.nonzero(self.psi_free)[0]

        meas = [i for i, (kind, j) in enumerate(where) if kind == "theta" and j in self._measurement_theta]
        meas_theta = [where[i][1] for i in meas]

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
            if meas:  # the position prior is the first fix: it carries the measurement offset
                D = self.first_fix_prior_rows(Jt[:, meas_theta])
                zp -= D @ theta[meas_theta]
                Jpr[:, meas] = D * scales[meas][None, :]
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

        gn = damped_gauss_newton(assemble, apply, (psi, theta), max_iter=self.max_iter if max_iter is None else max_iter)
        (psi, theta), z, Ja, cost, (r, chi2) = gn.x, gn.z, gn.Ja, gn.cost, gn.extra
        Hs = Ja.T @ Ja
        cov_s = np.linalg.pinv(Hs, rcond=1e-12)
        cov = cov_s * scales[:, None] * scales[None, :]
        params = np.array([psi[j] if kind == "psi" else theta[j] for kind, j in where])
        n_data = rows.size
        return Fit(active, psi, theta, names, params, cov, cost, chi2, n_data, n_data - len(names), gn.iterations,
                   gn.converged, r, z, Ja, scales)

    def _set_metric(self, psi) -> None:
        self.R = self.R_meas + self.lin.noise_covariance(psi, include_measurement=False)
        self._chol.clear()

    def base_fit(self) -> Fit:
        """Fit psi with R from the start point, recompute R at the fit and refit."""
        self._set_metric(self.psi_start)
        f = self.fit((), self.psi_start)
        self._set_metric(f.psi)
        return self.fit((), f.psi)

    def linearization_at(self, psi) -> Fit:
        """The base model linearised at ``psi`` (R taken there, no iteration): the
        Jacobians of a plan without data."""
        self._set_metric(psi)
        return self.fit((), psi, max_iter=0)

    # ------------------------------------------------------------------ residuals
    def residuals_rsw(self, fit: Fit) -> np.ndarray:
        """(m, 3) residuals (measured - model) in R, S, W of the fitted trajectory, m."""
        X = self.lin.trajectory(fit.psi, fit.theta)[self.lin.grid.measurement_index]
        res = fit.residual_m.reshape(3, self.m).T
        return inertial_to_rsw(X[:, :3], X[:, 3:], res)

    def first_fix_prior_rows(self, J_measurement: np.ndarray) -> np.ndarray:
        """Rows of the prior pseudo-observations for measurement-effect parameters.

        The position prior is centred on the first measured position (seed 000 Section 6,
        :func:`inference.estimation.priors.prior_spec`), so a measurement offset (a bias)
        enters it as it enters that fix: the position rows get the offset's Jacobian at the
        first measurement, divided by the prior sigma (exact for an offset linear in its
        parameters, as the registry's measurement effects are; the back-propagation of a
        first fix later than t = 0 is not applied to it).

        Args:
            J_measurement: (3m, q) Jacobian of the measured positions (Eq. 3 rows) with
                respect to measurement-effect parameters (natural units).

        Returns:
            (free psi, q) rows, zero outside the position parameters.
        """
        free = np.nonzero(self.psi_free)[0]
        D = np.zeros((free.size, J_measurement.shape[1]))
        for i, j in enumerate(free):
            if j < 3:  # x0, y0, z0 (Eq. 4 order): the row of axis j at the first measurement
                D[i] = J_measurement[j * self.m] / self.prior_sigma[j]
        return D

    def candidate_columns(self, fit: Fit, name: str) -> np.ndarray:
        """Whitened, scaled sensitivity columns of effect ``name`` at ``fit`` (augmented
        rows: on the prior pseudo-observations zeros, or for a measurement effect its
        offset of the first fix, :meth:`first_fix_prior_rows`), ``(rows of fit.Jw, n
        parameters)``."""
        _, _, Jt = self.evaluate(fit.psi, fit.theta)
        rows, L = self.whitener(np.arange(self.m))
        eff = get_effect(name)
        sl = self.theta_slices[name]
        sc = np.asarray(eff.scales)[None, :]
        Xw = scipy.linalg.solve_triangular(L, (Jt[:, sl] * sc)[rows], lower=True)
        prior = np.zeros((fit.Jw.shape[0] - Xw.shape[0], Xw.shape[1]))
        if eff.kind == "measurement":
            prior = self.first_fix_prior_rows(Jt[:, sl]) * sc
        return np.vstack([Xw, prior])

    def cross_validation_chi2(self, fit: Fit, folds) -> float:
        """Linearised K-fold cross-validation of a fit on all measurements: for each fold,
        one Gauss-Newton step from ``fit`` on the other measurements (and the priors), and
        the whitened sum of squares of its prediction of the fold (whitened by R restricted
        to the fold), summed over the folds.  At the optimum of a linear model the step is
        exactly the refit without the fold.

        Args:
            fit: a fit on all measurements.
            folds: index arrays of the held-out measurements, one per fold.

        Returns:
            The summed held-out chi^2 (dimensionless).
        """
        n = fit.n_data
        if n != 3 * self.m:
            raise ValueError(f"fit: expected a fit on all {self.m} measurements, got {n // 3}")
        _, L = self.whitener(np.arange(self.m))
        J = L @ fit.Jw[:n]  # time-major rows of the scaled Jacobian, m
        r = fit.residual_m[self._rows(np.arange(self.m))]
        zp, Jp = fit.z[n:], fit.Jw[n:]
        total = 0.0
        for test in folds:
            test = np.asarray(test, int)
            train = np.setdiff1d(np.arange(self.m), test)
            tr, te = (3 * train[:, None] + np.arange(3)).ravel(), (3 * test[:, None] + np.arange(3)).ravel()
            _, Lt = self.whitener(train)
            _, Lv = self.whitener(test)
            A = np.vstack([scipy.linalg.solve_triangular(Lt, J[tr], lower=True), Jp])
            b = np.concatenate([scipy.linalg.solve_triangular(Lt, r[tr], lower=True), zp])
            d = np.linalg.lstsq(A, b, rcond=1e-10)[0]
            e = scipy.linalg.solve_triangular(Lv, r[te] - J[te] @ d, lower=True)
            total += float(e @ e)
        return total
