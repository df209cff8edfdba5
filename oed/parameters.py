"""One registry of the estimable quantities: every parameter list of the designer, the
inference and the diagnosis is made here, and nowhere else.

Modelled on Orekit's ``ParameterDriver``: each quantity is a :class:`Parameter` with a name,
a unit, a *group* (what it is), a scale (its typical magnitude, for scaled solvers and
tables), physical bounds and a *status*:

* ``"estimate"``: solved for;
* ``"consider"``: uncertain, its covariance enters the error budget, but not solved for;
* ``"fixed"``: held at its value (still has sensitivities, e.g. the drag of a scenario
  with ``maneuver.estimate_drag = false``).

Two parameter vectors exist, one per model:

* the designer's linear model (seed 001 Eq. 1):
  ``phi = [dr0, ds0, dvr0, dvs0, a_d, a_1..a_n]`` (:func:`design_parameters`);
* the full dynamics (seed 000 Eq. 4, one thrust per segment):
  ``psi = [x0, y0, z0, vx0, vy0, vz0, a_d, a_1..a_n]`` (:func:`model_parameters`).

The candidate effects of the discrepancy workflow register their parameters with the same
class (group ``"effect"``, see :mod:`inference.dynamics.effects`).

Example:
    >>> from oed.parameters import design_parameters, is_thrust
    >>> ps = design_parameters(2)
    >>> ps.names
    ['dr0', 'ds0', 'dvr0', 'dvs0', 'drag', 'a1', 'a2']
    >>> [p.name for p in ps if p.group == "thrust"], is_thrust("a2"), is_thrust("drag")
    (['a1', 'a2'], True, False)
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from oed.results import plain

__all__ = [
    "GROUPS",
    "STATUSES",
    "Parameter",
    "ParameterSet",
    "thrust_name",
    "thrust_index",
    "is_thrust",
    "parameter_group",
    "parameter_unit",
    "design_parameters",
    "model_parameters",
]

GROUPS = ("position", "velocity", "drag", "thrust", "effect")
STATUSES = ("estimate", "consider", "fixed")
ACCEL_UNIT = "um/s^2"

_THRUST = re.compile(r"^a([1-9][0-9]*)$")


@dataclass(frozen=True)
class Parameter:
    """One named, scaled, bounded quantity.

    Args:
        name: identifier used in files and tables (``"a1"``, ``"drag"``, ``"x0"``,
            ``"srp.cr_area_to_mass_m2_kg"``).
        unit: unit of the value (``"m"``, ``"m/s"``, ``"um/s^2"``, ...).
        group: one of :data:`GROUPS`.
        scale: typical magnitude (same unit) used to scale solvers and information matrices.
        bounds: physically plausible ``(low, high)``.
        status: one of :data:`STATUSES`.
        segment: thrust-segment index (0-based) for group ``"thrust"``, else ``None``.
    """

    name: str
    unit: str
    group: str
    scale: float = 1.0
    bounds: tuple[float, float] = (-math.inf, math.inf)
    status: str = "estimate"
    segment: int | None = None

    def __post_init__(self):
        if self.group not in GROUPS:
            raise ValueError(f"group: expected one of {', '.join(GROUPS)}, got {self.group!r}")
        if self.status not in STATUSES:
            raise ValueError(f"status: expected one of {', '.join(STATUSES)}, got {self.status!r}")
        if not (self.scale > 0):
            raise ValueError(f"scale: expected a positive number for {self.name}, got {plain(self.scale)}")


class ParameterSet(tuple):
    """An ordered tuple of :class:`Parameter` with name look-ups."""

    def __new__(cls, params=()):
        params = tuple(params)
        names = [p.name for p in params]
        if len(set(names)) != len(names):
            raise ValueError(f"parameters: duplicate names in {names}")
        return super().__new__(cls, params)

    @property
    def names(self) -> list[str]:
        return [p.name for p in self]

    @property
    def units(self) -> dict[str, str]:
        return {p.name: p.unit for p in self}

    @property
    def scales(self) -> list[float]:
        return [p.scale for p in self]

    def index(self, name: str) -> int:  # type: ignore[override]
        for i, p in enumerate(self):
            if p.name == name:
                return i
        raise KeyError(f"parameter {name!r} is not one of {', '.join(self.names)}")

    def __getitem__(self, key):
        if isinstance(key, str):
            return tuple.__getitem__(self, self.index(key))
        return tuple.__getitem__(self, key)

    def group(self, *groups: str) -> "ParameterSet":
        """The parameters of the given groups, in order."""
        return ParameterSet(p for p in self if p.group in groups)

    def with_status(self, *statuses: str) -> "ParameterSet":
        return ParameterSet(p for p in self if p.status in statuses)

    @property
    def thrust(self) -> list[str]:
        """Names of the thrust-segment parameters, in segment order."""
        return [p.name for p in self if p.group == "thrust"]

    @property
    def accelerations(self) -> list[str]:
        """Names of the drag and thrust parameters (the ones a user reports)."""
        return [p.name for p in self if p.group in ("drag", "thrust")]

    def estimated(self) -> "ParameterSet":
        return self.with_status("estimate")


def thrust_name(segment: int) -> str:
    """Name of thrust segment ``segment`` (0-based): ``"a1"``, ``"a2"``, ..."""
    return f"a{int(segment) + 1}"


def thrust_index(name: str) -> int | None:
    """0-based segment index of a thrust parameter name, ``None`` for any other name."""
    m = _THRUST.match(name)
    return int(m.group(1)) - 1 if m else None


def is_thrust(name: str) -> bool:
    """Whether ``name`` names a thrust-segment magnitude (``a1``, ``a2``, ...)."""
    return thrust_index(name) is not None


_STATE_UNITS = {"dr0": ("m", "position"), "ds0": ("m", "position"), "dvr0": ("m/s", "velocity"),
                "dvs0": ("m/s", "velocity"), "x0": ("m", "position"), "y0": ("m", "position"),
                "z0": ("m", "position"), "vx0": ("m/s", "velocity"), "vy0": ("m/s", "velocity"),
                "vz0": ("m/s", "velocity")}


def parameter_group(name: str) -> str:
    """Group of a base-model parameter name (``"position"``, ..., ``"thrust"``); effect
    parameters (``"<effect>.<parameter>"``) are ``"effect"``."""
    if name in _STATE_UNITS:
        return _STATE_UNITS[name][1]
    if name == "drag":
        return "drag"
    if is_thrust(name):
        return "thrust"
    if "." in name:
        return "effect"
    raise KeyError(f"parameter {name!r}: not a parameter of the registry")


def parameter_unit(name: str) -> str:
    """Unit of a base-model parameter (``m``, ``m/s`` or ``um/s^2``).

    Raises:
        KeyError: ``name`` is not a base-model parameter; an effect parameter
            (``"<effect>.<parameter>"``) carries its unit in its :class:`Parameter`
            (``inference.dynamics.effects.Effect.parameter_set``).
    """
    if name in _STATE_UNITS:
        return _STATE_UNITS[name][0]
    if parameter_group(name) == "effect":
        raise KeyError(f"parameter {name!r}: an effect parameter; its unit is in the effect registry")
    return ACCEL_UNIT


def _accelerations(n_segments: int, estimate_drag: bool, include_fixed_drag: bool) -> list[Parameter]:
    if isinstance(n_segments, bool) or not (isinstance(n_segments, int) and n_segments >= 0):
        raise ValueError(f"n_segments: expected a non-negative integer, got {plain(n_segments)}")
    out = []
    if estimate_drag or include_fixed_drag:
        out.append(Parameter("drag", ACCEL_UNIT, "drag", 1.0, (0.0, math.inf),
                             "estimate" if estimate_drag else "fixed"))
    out += [Parameter(thrust_name(k), ACCEL_UNIT, "thrust", 10.0, (-math.inf, math.inf), segment=k)
            for k in range(n_segments)]
    return out


def design_parameters(n_segments: int, estimate_drag: bool = True) -> ParameterSet:
    """phi of seed 001 Eq. 1: radial / along-track initial deviations, drag (when
    estimated) and one thrust per segment.  Scales: 10 m, 0.01 m/s, 1 and 10 um/s^2."""
    state = [Parameter(n, *_STATE_UNITS[n], scale=10.0 if _STATE_UNITS[n][0] == "m" else 0.01)
             for n in ("dr0", "ds0", "dvr0", "dvs0")]
    return ParameterSet(state + _accelerations(n_segments, estimate_drag, False))


def model_parameters(n_segments: int, estimate_drag: bool = True) -> ParameterSet:
    """psi of seed 000 Eq. 4 with one thrust per segment: the initial GCRF state, the drag
    (always a slot; status ``"fixed"`` when not estimated) and the thrusts.
    Scales: 10 m, 0.01 m/s, 1 and 10 um/s^2."""
    state = [Parameter(n, *_STATE_UNITS[n], scale=10.0 if _STATE_UNITS[n][0] == "m" else 0.01)
             for n in ("x0", "y0", "z0", "vx0", "vy0", "vz0")]
    return ParameterSet(state + _accelerations(n_segments, estimate_drag, True))

