"""Damped Gauss-Newton (Levenberg-Marquardt) on a whitened least-squares problem
``min_x |z(x)|^2``: the solver of the linearised and batch fits of seed 000 Eq. 9
(:mod:`inference.estimation.linearized`) and of the discrepancy workflow
(:mod:`inference.workflows.diagnose`).

With the whitened augmented residual ``z`` (measurements through ``R^-1/2``, priors as
pseudo-observations) and its Jacobian ``Ja`` with respect to scaled parameters, a step is

    delta = (Ja^T Ja + lambda diag(Ja^T Ja))^-1 Ja^T z,

with the damping ``lambda`` raised tenfold until the cost falls and lowered tenfold after
each accepted step; at the optimum ``(Ja^T Ja)^-1`` is the (scaled) posterior covariance.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["GaussNewtonResult", "damped_gauss_newton"]


@dataclass
class GaussNewtonResult:
    """Outcome of :func:`damped_gauss_newton`.

    Attributes:
        x: the solution (whatever type ``apply`` returns).
        z, Ja: whitened residual and its Jacobian at ``x`` (scaled parameters).
        cost: ``assemble``'s cost at ``x``.
        extra: ``assemble``'s fourth output at ``x``.
        iterations: iterations made.
        converged: whether a stopping test (not ``max_iter``, not a stall) ended the iteration.
        status: ``"converged"``, ``"stalled"`` (no damping lowers the cost although the
            Gauss-Newton decrement says the optimum is further away: a wrong Jacobian, or a
            start outside the region the linearisation describes) or ``"iteration limit"``.
        decrement: the last predicted Gauss-Newton decrement ``g^T H^-1 g`` (chi-square units).
        history: one dict per accepted step: ``iteration``, ``cost``, ``damping``, ``max_step``.
    """

    x: object
    z: np.ndarray
    Ja: np.ndarray
    cost: float
    extra: object
    iterations: int
    converged: bool
    history: list = field(default_factory=list)
    status: str = "converged"
    decrement: float = float("nan")


def damped_gauss_newton(assemble, apply, x0, *, max_iter: int = 30, step_tol: float = 1e-5,
                        cost_rtol: float = 1e-7, decrement_tol: float = 1e-4) -> GaussNewtonResult:
    """Levenberg-Marquardt on a whitened least-squares problem ``min |z(x)|^2``.

    Args:
        assemble: ``x -> (z, Ja, cost, extra)``: whitened augmented residual, its Jacobian
            with respect to the scaled parameters (``dz/ddelta`` with the sign such that
            the Gauss-Newton step is ``solve(Ja^T Ja, Ja^T z)``), ``cost = z @ z`` (or the
            part to minimise) and anything to carry along.
        apply: ``(x, delta) -> x_new`` for a scaled step ``delta``.
        x0: start.
        max_iter: iteration limit (the result says whether it converged).
        step_tol, cost_rtol: stop after a step below ``step_tol`` (scaled units) or a
            relative cost decrease below ``cost_rtol``.
        decrement_tol: stop before evaluating when the undamped Gauss-Newton step would
            lower the cost by less than this (chi-square units: 1e-4 moves the estimate by
            about 0.01 sigma), which saves the futile damped retries at the optimum.  When no
            damping lowers the cost, the fit counts as converged only if the decrement is
            below ``max(100 decrement_tol, 1e-10 cost)`` (rounding of the cost): a larger one
            is a stall, not an optimum.

    Returns:
        :class:`GaussNewtonResult` with the per-iteration history ``(cost, damping)``.
    """
    x = x0
    z, Ja, cost, extra = assemble(x)
    lam = 1e-3
    history = [{"iteration": 0, "cost": cost, "damping": None}]
    converged, status, dec = False, "iteration limit", float("nan")
    it = 0
    for it in range(1, max_iter + 1):
        g = Ja.T @ z
        H = Ja.T @ Ja
        dH = np.diag(H).copy()
        dH[dH <= 0] = 1.0
        try:
            full = np.linalg.solve(H, g)
            dec = float(g @ full)
            if dec < decrement_tol:
                # at the optimum to within the tolerance: one undamped step lands on it (exactly
                # for a linear model), then stop without the futile damped retries
                x_n = apply(x, full)
                z_n, Ja_n, cost_n, extra_n = assemble(x_n)
                if cost_n <= cost:
                    x, z, Ja, cost, extra = x_n, z_n, Ja_n, cost_n, extra_n
                    history.append({"iteration": it, "cost": cost, "damping": 0.0,
                                    "max_step": float(np.max(np.abs(full)))})
                converged, status = True, "converged"
                break
        except np.linalg.LinAlgError:
            dec = float("inf")
        improved = False
        for _ in range(12):
            try:
                delta = np.linalg.solve(H + lam * np.diag(dH), g)
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            x_n = apply(x, delta)
            z_n, Ja_n, cost_n, extra_n = assemble(x_n)
            if cost_n <= cost:
                improved = True
                break
            lam *= 10.0
        if not improved:  # no decrease possible: at the minimum to rounding, or a stall
            converged = bool(dec <= max(100.0 * decrement_tol, 1e-10 * cost))
            status = "converged" if converged else "stalled"
            break
        dcost = cost - cost_n
        x, z, Ja, cost, extra = x_n, z_n, Ja_n, cost_n, extra_n
        history.append({"iteration": it, "cost": cost, "damping": lam, "max_step": float(np.max(np.abs(delta)))})
        lam = max(lam / 10.0, 1e-9)
        if np.max(np.abs(delta)) < step_tol or dcost < cost_rtol * max(cost, 1.0):
            converged, status = True, "converged"
            break
    return GaussNewtonResult(x, z, Ja, cost, extra, it, converged, history, status, dec)
