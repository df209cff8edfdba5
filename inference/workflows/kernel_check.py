"""The modelling-error kernel checked on the quantity it is used for: the thrust error.

The linearised fit's thrust estimate is linear in the modelling error: with ``J_n`` the
positions' Jacobian with respect to the step-averaged error ``n`` (seed 000 Eq. 9,
:meth:`inference.dynamics.linearization.Linearization.noise_jacobian`) and ``G`` the fit's gain
``(J^T R^-1 J + P0^-1)^-1 J^T R^-1`` (``R = sigma^2 I + J_n Sigma_n J_n^T``, seed 000 Eq. 10 in
the metric), a modelling error ``n`` moves the thrust by ``g . n`` with ``g = G_thrust J_n``.  The
kernel predicts ``E[(g . n)^2] = sum_axis g_a Sigma_a g_a^T`` (the axes independent; the empirical
covariance of :mod:`inference.noise.empirical` adds its cross terms ``2 g_a Sigma_ab g_b^T``); the realised
value is ``(g . n_j)^2`` for the whole truth-minus-model error ``n_j`` of arcs of the orbit at other
RAAN (brahe along the orbit, :func:`inference.truth.model_error.model_error_series`, the series the
calibration fits).  Their ratio is the squared normalised thrust error the kernel would give on
noise-free data, per axis and in total, and the cross-axis terms ``2 E[(g_a . n_a)(g_b . n_b)]``
show what the independent-axis kernel leaves out.

Measured with 36 arcs per orbit (docs/validation/monte-carlo.md, "The kernel check"): the auto kernel's total ratio is
0.51 at 350 km SSO (16 h, 8 h firing; the radial / along-track cross term, -0.0019 (um/s^2)^2, is
missing), 0.63 on seed 000's orbit, 0.43 at 600 km / 30 deg, 0.82 on a 6 h SSO arc; the empirical
covariance's 0.94, 1.29, 1.16 and 1.26.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np

from inference.noise.empirical import step_averages
from oed.parameters import is_thrust
from oed.scenario import Scenario, scenario_from_dict

__all__ = ["ThrustFunctional", "thrust_functional", "step_averages", "KernelCheck", "kernel_check"]

AXES = ("radial", "along_track", "cross_track")
PAIRS = ((0, 1), (0, 2), (1, 2))


@dataclass
class ThrustFunctional:
    """``g`` per thrust parameter on the model's step grid and the kernel's prediction.

    Attributes:
        names: the thrust parameters (``a1``, ...).
        weights: ``(len(names), K, 3)`` um/s^2 of thrust per um/s^2 of step-averaged RSW error.
        nodes_s: ``(K + 1,)`` the step grid, s.
        predicted_um2_s4: ``(len(names), 3)`` the kernel's variance of ``g_a . n_a`` per axis.
        sigma_um_s2: the fit's posterior sigma of each thrust parameter (GPS noise and kernel).
        predicted_cross_um2_s4: ``(len(names), 3)`` the kernel's ``2 E[(g_a . n_a)(g_b . n_b)]``
            for the axis pairs :data:`PAIRS` (zero for the kernels, whose axes are independent;
            the empirical covariance's, :mod:`inference.noise.empirical`).
    """

    names: list[str]
    weights: np.ndarray
    nodes_s: np.ndarray
    predicted_um2_s4: np.ndarray
    sigma_um_s2: np.ndarray
    predicted_cross_um2_s4: np.ndarray | None = None

    def apply(self, noise_rsw_um_s2: np.ndarray) -> np.ndarray:
        """``(len(names), 3)``: the thrust error of each axis of a ``(K, 3)`` step-averaged error."""
        n = np.asarray(noise_rsw_um_s2, dtype=float)
        if n.shape != self.weights.shape[1:]:
            raise ValueError(f"noise_rsw_um_s2: expected shape {self.weights.shape[1:]} (steps, RSW), got {n.shape}")
        return np.einsum("pka,ka->pa", self.weights, n)


def thrust_functional(scenario: Scenario, times_s=None, *, compiled: bool = True) -> ThrustFunctional:
    """The thrust functional ``g`` of the linearised fit at the scenario's nominal parameters.

    Args:
        scenario: a scenario with a concrete kernel (``kernel = "explicit"``).
        times_s: measurement times (default the scenario's plan).
        compiled: compile the variational step (cached on disk).
    """
    from inference.dynamics.linearization import Linearization
    from inference.estimation.priors import prior_spec

    tau = scenario.uniform_times_s() if times_s is None else np.asarray(times_s, dtype=float)
    lin = Linearization(scenario, tau, compiled=compiled)
    psi = lin.nominal_psi()
    pos, Jp, _ = lin.evaluate(psi)
    names = list(lin.parameter_names)
    spec = prior_spec(scenario, tau, pos, names=names)
    fi = np.array([i for i, k in enumerate(spec.kinds) if k != "fixed"])
    Jn = lin.noise_jacobian(psi)
    R = lin.noise_covariance(psi, jacobian=Jn)
    J = Jp[:, fi]
    RiJ = np.linalg.solve(R, J)
    F = J.T @ RiJ + np.diag(1.0 / spec.sigma[fi] ** 2)
    G = np.linalg.solve(F, RiJ.T)
    cov = np.linalg.inv(F)
    rows = [j for j, i in enumerate(fi) if is_thrust(names[i])]
    g = (G[rows] @ Jn).reshape(len(rows), -1, 3)
    cross = np.zeros((len(rows), len(PAIRS)))
    S = lin.empirical_covariance()
    if S is not None:  # the empirical covariance, with its cross-axis terms
        K = g.shape[1]
        S4 = S.reshape(K, 3, K, 3)
        pair = lambda a, b: np.einsum("pk,kl,pl->p", g[:, :, a], S4[:, a, :, b], g[:, :, b])  # noqa: E731
        pred = np.stack([pair(a, a) for a in range(3)], axis=1)
        cross = np.stack([2.0 * pair(a, b) for a, b in PAIRS], axis=1)
    else:
        sig = lin.axis_step_covariances()
        pred = np.array([[g[p, :, a] @ sig[a] @ g[p, :, a] for a in range(3)] for p in range(len(rows))])
    return ThrustFunctional([names[fi[j]] for j in rows], g, np.asarray(lin.grid.nodes_s, dtype=float), pred,
                            np.sqrt(np.diag(cov)[rows]), cross)


@dataclass
class KernelCheck:
    """Realised against predicted thrust error of the modelling error on ``arcs`` arcs (see the
    module docstring); every array's first axis is the thrust parameter."""

    scenario_name: str
    names: list[str]
    raan_deg: list[float]
    predicted_um2_s4: np.ndarray  # (p, 3)
    errors_um_s2: np.ndarray  # (p, arcs, 3): g_a . n_a of every arc
    sigma_um_s2: np.ndarray  # (p,)
    extra: dict = field(default_factory=dict)
    force_errors_um_s2: dict = field(default_factory=dict)  # force -> (p, arcs): its total g . n
    predicted_cross_um2_s4: np.ndarray | None = None  # (p, 3): the kernel's 2 E[e_a e_b] for PAIRS

    @property
    def predicted_total_um2_s4(self) -> np.ndarray:
        """``(p,)`` the predicted variance of the total thrust error: the axes' and, with the
        empirical covariance, their cross terms."""
        cross = 0.0 if self.predicted_cross_um2_s4 is None else self.predicted_cross_um2_s4.sum(axis=1)
        return self.predicted_um2_s4.sum(axis=1) + cross

    @property
    def realised_by_force_um2_s4(self) -> dict:
        """Per force of the model error (gravity truncation, drag, SRP, Sun, Moon): ``(p,)``
        mean square over the arcs of the thrust error it alone causes (the functional is
        linear, so the forces' errors add up to the total; their squares need not)."""
        return {k: np.mean(v**2, axis=1) for k, v in self.force_errors_um_s2.items()}

    @property
    def realised_um2_s4(self) -> np.ndarray:
        """``(p, 3)`` mean square of each axis' thrust error over the arcs."""
        return np.mean(self.errors_um_s2**2, axis=1)

    @property
    def cross_um2_s4(self) -> np.ndarray:
        """``(p, 3)`` realised cross terms ``2 mean(e_a e_b)`` for (R, T), (R, N), (T, N)."""
        e = self.errors_um_s2
        return np.stack([2.0 * np.mean(e[:, :, a] * e[:, :, b], axis=1) for a, b in PAIRS], axis=1)

    @property
    def ratio(self) -> np.ndarray:
        """``(p,)`` realised mean square of the total thrust error over the kernel's prediction."""
        return np.mean(self.errors_um_s2.sum(axis=2) ** 2, axis=1) / self.predicted_total_um2_s4

    def to_dict(self) -> dict:
        out = {"scenario": self.scenario_name, "arcs": len(self.raan_deg), "raan_deg": self.raan_deg, "parameters": {}}
        for p, name in enumerate(self.names):
            pred, real = self.predicted_um2_s4[p], self.realised_um2_s4[p]
            total = self.errors_um_s2[p].sum(axis=1)
            lo, hi = _ratio_interval(self.ratio[p], len(self.raan_deg))
            out["parameters"][name] = {
                "sigma_um_s2": float(self.sigma_um_s2[p]),
                "predicted_um2_s4": dict(zip(AXES, pred.tolist())),
                "realised_um2_s4": dict(zip(AXES, real.tolist())),
                "axis_ratio": dict(zip(AXES, (real / np.where(pred > 0, pred, np.nan)).tolist())),
                "cross_um2_s4": dict(zip(("radial_along", "radial_cross", "along_cross"), self.cross_um2_s4[p].tolist())),
                "predicted_cross_um2_s4": dict(zip(("radial_along", "radial_cross", "along_cross"),
                                                   (np.zeros(3) if self.predicted_cross_um2_s4 is None
                                                    else self.predicted_cross_um2_s4[p]).tolist())),
                "predicted_total_um2_s4": float(self.predicted_total_um2_s4[p]),
                "ratio": float(self.ratio[p]), "ratio_95": [lo, hi],
                "normalised_errors": (total / math.sqrt(self.predicted_total_um2_s4[p])).tolist(),
                "realised_by_force_um2_s4": {k: float(v[p]) for k, v in self.realised_by_force_um2_s4.items()}}
        return {**out, **self.extra}


def _ratio_interval(ratio: float, n: int) -> tuple[float, float]:
    """95 % interval of a mean-square ratio from ``n`` arcs, as if they were independent normal
    draws (chi^2 with n degrees of freedom)."""
    from scipy import stats

    return float(ratio * n / stats.chi2.ppf(0.975, n)), float(ratio * n / stats.chi2.ppf(0.025, n))


def kernel_check(scenario: Scenario, arcs: int = 12, *, step_s: float = 5.0, progress: bool = False,
                 compiled: bool = True) -> KernelCheck:
    """The kernel's predicted thrust error against the realised one on ``arcs`` arcs of the orbit.

    The arcs' RAAN are the scenario's plus ``(j + 1/2) 360 / arcs`` deg, between the calibration's
    (which sit at multiples of ``360 / calibration arcs``), so the check is not on the arcs the
    kernel was fitted to.

    Args:
        scenario: the scenario, with a concrete kernel (resolve ``"auto"`` first).
        arcs: number of arcs (>= 2).
        step_s: sampling of the model-error series, s.
        progress: progress bars.
        compiled: compile the variational step.
    """
    from inference.truth.model_error import model_error_series

    if not (isinstance(arcs, int) and arcs >= 2):
        raise ValueError(f"arcs: expected an integer >= 2, got {arcs!r}")
    if scenario.inference.kernel in ("auto", "empirical"):
        raise ValueError(f"scenario: kernel = '{scenario.inference.kernel}' is unresolved; pass the scenario through "
                         "resolve_kernel first")
    fn = thrust_functional(scenario, compiled=compiled)
    hours = (math.floor(float(fn.nodes_s[-1]) / step_s) + 1) * step_s / 3600.0  # covers the grid
    raans, errors, by_force = [], [], {}
    for j in range(arcs):
        raan = (scenario.orbit.raan_deg + 360.0 * (j + 0.5) / arcs) % 360.0
        doc = copy.deepcopy(scenario.raw)
        doc["orbit"]["raan_deg"] = raan
        other = scenario_from_dict(doc, source=f"{scenario.name} at RAAN {raan:g} deg")
        me = model_error_series(other, hours=hours, step_s=step_s, progress=progress)
        errors.append(fn.apply(step_averages(fn.nodes_s, me.times_s, me.total_rsw_um_s2)))
        for force, part in me.components_rsw_um_s2.items():
            by_force.setdefault(force, []).append(fn.apply(step_averages(fn.nodes_s, me.times_s, part)).sum(axis=1))
        raans.append(float(raan))
    return KernelCheck(scenario.name, fn.names, raans, fn.predicted_um2_s4, np.stack(errors, axis=1), fn.sigma_um_s2,
                       force_errors_um_s2={k: np.stack(v, axis=1) for k, v in by_force.items()},
                       predicted_cross_um2_s4=fn.predicted_cross_um2_s4)
