"""The design problem assembled from a scenario: linear model, noise, prior, criterion,
scaling and mission constraints.  Shared by the local IPOPT solvers (:mod:`oed.design.local`)
and the convex relaxation (:mod:`oed.design.relaxation`)."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from oed.design.information import (
    criterion_from_covariance,
    criterion_indices,
    posterior_covariance,
    prior_information,
)
from oed.design.linear_model import measurement_matrix, sensitivity_model
from oed.parameters import parameter_group
from oed.scenario import Scenario, ScenarioError

__all__ = ["DesignProblem", "design_problem"]


@dataclass
class DesignProblem:
    """Everything the optimisers need, in SI units (s, m, m/s, um/s^2).

    ``scale`` is the diagonal of D: the information matrix is handled as ``D F D`` with
    ``D_jj = 1/sqrt(F_jj)`` at the scenario's uniform schedule, so IPOPT sees a problem of
    unit-diagonal information whatever the parameter units.
    """

    names: list[str]
    r0_m: float
    T_s: float
    segments_s: np.ndarray
    estimate_drag: bool
    m: int
    sigma_m: float
    prior_info: np.ndarray
    criterion: str
    idx: list[int]
    min_spacing_s: float
    blackout_s: np.ndarray
    scale: np.ndarray
    min_segment_s: float
    firing_budget_s: float
    min_coast_s: float
    grid_step_s: float
    multistart: int
    tau_nominal_s: np.ndarray
    measurement_covariance: np.ndarray | None = None

    @property
    def acceleration_index(self) -> list[int]:
        """Indices in :attr:`names` of drag and the thrusts (the parameters a user reports)."""
        return [i for i, p in enumerate(self.names) if parameter_group(p) in ("drag", "thrust")]

    # --- numeric evaluation ---------------------------------------------------------

    def H(self, tau_s, segments_s=None) -> np.ndarray:
        seg = self.segments_s if segments_s is None else np.asarray(segments_s, dtype=float)
        return measurement_matrix(tau_s, seg, self.T_s, self.r0_m, self.estimate_drag)

    def covariance(self, tau_s, segments_s=None) -> np.ndarray:
        Sy = self.sigma_m**2 if self.measurement_covariance is None else self.measurement_covariance
        return posterior_covariance(self.H(tau_s, segments_s), Sy, self.prior_info)

    def sigma(self, tau_s, segments_s=None) -> dict[str, float]:
        return dict(zip(self.names, np.sqrt(np.diag(self.covariance(tau_s, segments_s))).tolist()))

    def value(self, tau_s, segments_s=None) -> float:
        return criterion_from_covariance(self.covariance(tau_s, segments_s), self.idx, self.criterion)

    # --- symbolic pieces --------------------------------------------------------------

    @property
    def model(self):
        return sensitivity_model(self.r0_m, self.segments_s.shape[0], self.estimate_drag)

    def scaled_information_sym(self, tau, seg_a, seg_b):
        """``D F D`` as a CasADi expression of symbolic times and segment bounds (s)."""
        H = self.model.symbolic_H(tau, seg_a, seg_b, self.T_s)
        D = ca.DM(np.diag(self.scale))
        if self.measurement_covariance is None:
            info = ca.mtimes(H.T, H) / self.sigma_m**2
        else:
            W = ca.DM(np.linalg.inv(self.measurement_covariance))
            info = ca.mtimes([H.T, W, H])
        return ca.mtimes([D, info + ca.DM(self.prior_info), D])

    def grid_rows(self, t_s: np.ndarray, segments_s=None) -> np.ndarray:
        """Scaled per-time information factors G_j (N, p, 2): F_s = D P0 D + sum_j G_j G_j^T."""
        H = self.H(t_s, segments_s)
        N = t_s.size
        G = np.stack([H[:N], H[N:]], axis=2) / self.sigma_m  # (N, p, 2)
        return G * self.scale[None, :, None]

    # --- feasibility --------------------------------------------------------------------

    def time_violations(self, tau_s, tol_s: float = 1e-6) -> list[str]:
        """Constraint violations of a measurement schedule (empty list = feasible)."""
        tau = np.asarray(tau_s, dtype=float)
        problems = []
        if tau.size != self.m:
            problems.append(f"{tau.size} measurements instead of {self.m}")
        if tau.min() < -tol_s or tau.max() > self.T_s + tol_s:
            problems.append("a measurement lies outside [0, T]")
        gaps = np.diff(tau)
        if gaps.size and gaps.min() < self.min_spacing_s - tol_s:
            problems.append(f"spacing {gaps.min():.3f} s below the minimum {self.min_spacing_s:.3f} s")
        for a, b in self.blackout_s:
            if np.any((tau > a + tol_s) & (tau < b - tol_s)):
                problems.append(f"a measurement lies in the blackout [{a}, {b}] s")
        return problems

    def segment_violations(self, segments_s, tol_s: float = 1e-6) -> list[str]:
        seg = np.asarray(segments_s, dtype=float)
        problems = []
        if seg[0, 0] < -tol_s:
            problems.append("the first segment starts before t = 0")
        lengths = seg[:, 1] - seg[:, 0]
        if lengths.min() < self.min_segment_s - tol_s:
            problems.append(f"a segment is shorter than {self.min_segment_s} s")
        if seg.shape[0] > 1 and np.min(seg[1:, 0] - seg[:-1, 1]) < -tol_s:
            problems.append("segments overlap")
        if lengths.sum() > self.firing_budget_s + tol_s:
            problems.append(f"total firing {lengths.sum():.1f} s exceeds the budget {self.firing_budget_s:.1f} s")
        if self.estimate_drag and seg[-1, 1] > self.T_s - self.min_coast_s + tol_s:
            problems.append(f"the final coast is shorter than {self.min_coast_s} s")
        return problems

    # --- bounds and repairs shared by the IPOPT problems ----------------------------------

    def time_bounds(self, tau0: np.ndarray):
        """Per-measurement bounds [0, T] tightened by the blackout side each start chose,
        divided by T (the IPOPT variables)."""
        T = self.T_s
        lb = np.zeros(self.m)
        ub = np.full(self.m, T)
        for a, b in self.blackout_s:
            before = tau0 <= a
            if np.any(before):
                k = np.nonzero(before)[0][-1]
                ub[: k + 1] = np.minimum(ub[: k + 1], a)
            if np.any(~before):
                k = np.nonzero(~before)[0][0]
                lb[k:] = np.maximum(lb[k:], b)
        return lb / T, ub / T

    def segment_bounds(self):
        """Bounds of the scaled segment starts and ends (the last end before the final coast)."""
        n, T = self.segments_s.shape[0], self.T_s
        end_max = (T - self.min_coast_s) / T if self.estimate_drag else 1.0
        return np.zeros(2 * n), np.concatenate([np.full(n, end_max), np.full(n, end_max)])

    def repair_segments(self, seg) -> np.ndarray:
        """Remove the sub-second constraint violations IPOPT's tolerance leaves on segments."""
        seg = np.array(seg, dtype=float)
        end_max = self.T_s - self.min_coast_s if self.estimate_drag else self.T_s
        seg[0, 0] = max(seg[0, 0], 0.0)
        for k in range(seg.shape[0]):
            if k:
                seg[k, 0] = max(seg[k, 0], seg[k - 1, 1])
            seg[k, 1] = max(seg[k, 1], seg[k, 0] + self.min_segment_s)
        excess = np.sum(seg[:, 1] - seg[:, 0]) - self.firing_budget_s
        if excess > 0:
            k = int(np.argmax(seg[:, 1] - seg[:, 0]))
            seg[k, 1] -= excess
        over = seg[-1, 1] - end_max
        if over > 0:
            seg -= over  # shift the block earlier; feasible when the violation is IPOPT-sized
            seg[0, 0] = max(seg[0, 0], 0.0)
        return seg

    def random_segments(self, rng) -> np.ndarray:
        """A random feasible segment layout (same count, lengths summing to the budget or less)."""
        n, T = self.segments_s.shape[0], self.T_s
        end_max = T - self.min_coast_s if self.estimate_drag else T
        total = min(self.firing_budget_s, end_max)
        lengths = self.min_segment_s + rng.dirichlet(np.ones(n)) * max(total - n * self.min_segment_s, 0.0)
        slack = max(end_max - lengths.sum(), 0.0)
        gaps = rng.dirichlet(np.ones(n + 1)) * slack
        starts = np.cumsum(np.concatenate([[gaps[0]], lengths[:-1] + gaps[1:-1]]))
        return np.stack([starts, starts + lengths], axis=1)


def design_problem(
    scenario: Scenario,
    criterion: str | None = None,
    parameters=None,
    measurement_covariance: np.ndarray | None = None,
    along_track_only: bool = True,
) -> DesignProblem:
    """Assemble the :class:`DesignProblem` of a scenario.

    ``criterion``/``parameters`` override the scenario's ``[design]`` table;
    ``along_track_only=False`` (the full-model designer, which uses the problem for its
    constraints only) accepts planned thrust directions.

    Raises:
        ScenarioError: a segment with a planned thrust direction other than along-track
            (the linear model of seed 001 has along-track thrust only).
    """
    man, meas, des = scenario.maneuver, scenario.measurements, scenario.design
    if along_track_only and not man.along_track:
        pitch, yaw = (", ".join(f"{x:g}" for x in v) for v in (man.thrust_pitch_deg, man.thrust_yaw_deg))
        raise ScenarioError(
            f"maneuver.thrust_pitch_deg / thrust_yaw_deg: the CW (seed 001) linear model is along-track only, but "
            f"the scenario plans pitch [{pitch}] deg and yaw [{yaw}] deg; the full-dynamics model (--model full) "
            "handles directed thrust"
        )
    names = scenario.design_parameters.names
    crit = criterion or des.criterion
    params = parameters if parameters is not None else des.parameters
    if crit != des.criterion and parameters is None and crit != "variance":
        params = None
    idx = criterion_indices(names, crit, params)
    pr = scenario.prior
    P0 = prior_information(names, pr.position_sigma_m, pr.velocity_sigma_m_s, pr.acceleration_sigma_um_s2,
                           pr.drag_sigma_um_s2)
    tau0 = scenario.uniform_times_s()
    m = tau0.size
    if measurement_covariance is not None:
        measurement_covariance = np.asarray(measurement_covariance, dtype=float)
        if measurement_covariance.shape != (2 * m, 2 * m):
            raise ScenarioError(
                f"measurement_covariance: expected shape ({2 * m}, {2 * m}) for {m} measurements, "
                f"got {measurement_covariance.shape}"
            )
    seg = man.segments_s
    H0 = measurement_matrix(tau0, seg, man.duration_s, scenario.orbit.reference_radius_m, man.estimate_drag)
    info0 = H0.T @ H0 / meas.sigma_m**2 + P0
    scale = 1.0 / np.sqrt(np.diag(info0))
    firing = float(np.sum(seg[:, 1] - seg[:, 0]))
    budget = des.firing_budget_h * 3600.0 if des.firing_budget_h is not None else firing
    current_coast = man.duration_s - float(seg[-1, 1])
    coast = des.min_coast_h * 3600.0 if des.min_coast_h is not None else (current_coast if man.estimate_drag else 0.0)
    if man.estimate_drag and coast <= 0:
        raise ScenarioError(
            "design.min_coast_h: drag is estimated, so a thrust-free coast of positive length is required "
            "(seed 001, Section III)"
        )
    min_seg = des.min_segment_h * 3600.0
    if des.optimize != "measurements":
        n = man.n_segments
        if n * min_seg > budget + 1e-9:
            raise ScenarioError(
                f"design.firing_budget_h: {budget / 3600:.3f} h cannot hold {n} segments of at least "
                f"{des.min_segment_h} h"
            )
        if budget + coast > man.duration_s + 1e-9 and n * min_seg + coast > man.duration_s + 1e-9:
            raise ScenarioError("design: segments and the minimum coast do not fit in the measurement period")
    return DesignProblem(
        names=names,
        r0_m=scenario.orbit.reference_radius_m,
        T_s=man.duration_s,
        segments_s=seg.copy(),
        estimate_drag=man.estimate_drag,
        m=m,
        sigma_m=meas.sigma_m,
        prior_info=P0,
        criterion=crit,
        idx=idx,
        min_spacing_s=meas.min_spacing_s,
        blackout_s=meas.blackout_s,
        scale=scale,
        min_segment_s=min_seg,
        firing_budget_s=budget,
        min_coast_s=coast,
        grid_step_s=des.grid_step_s,
        multistart=des.multistart,
        tau_nominal_s=tau0,
        measurement_covariance=measurement_covariance,
    )
