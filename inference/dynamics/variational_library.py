"""The compiled variational step of :class:`inference.dynamics.linearization.Linearization`: its
symbolic form, and its library's names and inputs key (:mod:`inference.dynamics.inputs_index`), so
a warm run finds the library without building the step."""

from __future__ import annotations

from inference.dynamics.effects import check_effect_names, get_effect
from inference.dynamics.inputs_index import input_key
from inference.dynamics.step import rk_step_function, variational_step_name

__all__ = ["COMPILE_FLAGS", "variational_library_of", "variational_step", "with_dynamics_effects"]

COMPILE_FLAGS = ("-O1", "-march=native", "-fPIC", "-shared", "-fno-math-errno")
"""-O1: the ~190k-instruction variational step compiles in ~15 s (-O3 takes minutes) and
runs at ~0.2 ms per step (degree 30, every effect on)."""


def variational_step(degree: int, method: str, gravity_mode: str, effects, n_segments: int, harmonics_degree):
    """The symbolic step of a :class:`Linearization` with these settings, and whether it carries the
    dynamics effects."""
    with_effects = with_dynamics_effects(effects)
    step = rk_step_function(degree, method, gravity_mode, variational=True, effects=with_effects,
                            n_segments=n_segments, harmonics_degree=harmonics_degree if with_effects else None)
    return step, with_effects


def with_dynamics_effects(effects) -> bool:
    return any(get_effect(n).kind == "dynamics" for n in check_effect_names(effects))


def variational_library_of(degree: int, method: str, gravity_mode: str, effects, n_segments: int,
                         harmonics_degree) -> tuple[str, str, str | None]:
    """``(library name, step name, inputs key)`` of the compiled variational step: the names
    :func:`rk_step_function` gives it, and the key on the inputs of its code
    (:mod:`inference.dynamics.inputs_index`), so a warm run finds the library without building
    the step symbolically (~3 s at degree 30)."""
    with_effects = with_dynamics_effects(effects)
    fname = variational_step_name(degree, method, gravity_mode, n_segments, effects=with_effects,
                                  harmonics_degree=harmonics_degree if with_effects else None)
    lib = f"thrust_oed_{fname}"
    return lib, fname, input_key(lib, COMPILE_FLAGS, extra=("rk_step_function variational step",))
