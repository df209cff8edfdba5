"""A density variation in the truth: NRLMSISE-00 drag scaled by the model's ``drag_variation``
shape (a test device of the diagnose matrix, issue 12).

The model's effect (:func:`inference.dynamics.effects.accel_drag_variation`) multiplies its
drag by ``1 + f`` with

    f(t, r) = c_t (t/T - 1/2) + c_c (r_hat . s_hat) + c_s (r_hat . e_2),   e_2 = (k x s_hat)/|k x s_hat|,

T the arc, s_hat the Sun's direction and k the Earth's pole: a relative density change over
the arc and a once-per-revolution density wave locked to the Sun.  The truth applies the same
``f`` to its own NRLMSISE-00 density (which already carries the real diurnal bulge): brahe's
drag term stays as it is and the control input adds ``accel_drag(x, f rho)`` (drag is linear in
the density), ``rho`` from ``brahe.density_nrlmsise00`` under the installed space weather and
``s_hat`` from brahe's low-precision ``sun_position``.  So a strength in the effect's own units
means the same in the truth as in the model.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from inference.truth.forces import ForceToggles

__all__ = ["check_density_variation", "density_variation_drag", "density_factor"]


def check_density_variation(coefficients, duration_s: float) -> None:
    """Validate ``drag_density_variation`` = (c_t, c_c, c_s) and, with a trend, its arc ``duration_s``."""
    if len(coefficients) != 3 or not all(np.isfinite(float(c)) for c in coefficients):
        raise ValueError(f"drag_density_variation: expected 3 finite numbers (trend, diurnal_cos, diurnal_sin), "
                         f"got {tuple(coefficients)}")
    if coefficients[0] != 0.0 and not duration_s > 0.0:
        raise ValueError(f"drag_variation_duration_s: a density trend needs the arc's duration > 0 s, got {duration_s:g}")


def density_factor(coefficients, duration_s: float, t_s: float, r_eci, s_eci) -> float:
    """``f(t, r)`` of the module docstring (``r_eci``, ``s_eci``: the spacecraft's and the Sun's
    GCRF positions, any length unit)."""
    ct, cc, cs = (float(c) for c in coefficients)
    rh = np.asarray(r_eci, float) / np.linalg.norm(r_eci)
    sh = np.asarray(s_eci, float) / np.linalg.norm(s_eci)
    e2 = np.cross([0.0, 0.0, 1.0], sh)
    e2 /= np.linalg.norm(e2)
    trend = ct * (t_s / duration_s - 0.5) if ct else 0.0
    return trend + cc * float(rh @ sh) + cs * float(rh @ e2)


def density_variation_drag(forces: "ForceToggles", epoch):
    """The density variation's extra drag as a term of the truth's control input.

    Args:
        forces: the toggles (``drag_density_variation``, ``drag_variation_duration_s``; drag on, NRLMSISE-00).
        epoch: brahe ``Epoch`` of t = 0.

    Returns:
        ``extra(t, x, p) -> (3,)`` GCRF acceleration, m/s^2 (``p`` the propagator parameters
        ``[mass, drag area, Cd, ...]``), or ``None`` when every coefficient is 0.

    Raises:
        ValueError: a variation with drag off or another density model, or without the epoch.
    """
    coef = tuple(float(c) for c in forces.drag_density_variation)
    if not any(coef):
        return None
    import brahe as bh

    if not (forces.drag and forces.drag_scale > 0 and forces.drag_model == "nrlmsise00"):
        raise ValueError("drag_density_variation: scales the NRLMSISE-00 density; it needs drag on with drag_model "
                         "'nrlmsise00'")
    if epoch is None:
        raise ValueError("drag_density_variation: needs the epoch")
    T = float(forces.drag_variation_duration_s)

    def extra(t, x, p):
        e = epoch + float(t)
        rot = bh.rotation_eci_to_ecef(e)
        r = np.asarray(x[:3], dtype=float)
        f = density_factor(coef, T, float(t), r, bh.sun_position(e))
        rho = bh.density_nrlmsise00(e, rot @ r)
        return np.asarray(bh.accel_drag(np.asarray(x[:6], dtype=float), f * rho, float(p[0]), float(p[1]),
                                        float(p[2]), rot), dtype=float)

    return extra
