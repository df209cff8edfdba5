"""Start the compiles a command needs before its other work, so that on a cold cache the C
compiler (a separate process, one core) runs while Python calibrates the kernel, reads the
data or builds the other model on the other core.

:func:`start_compiles` starts, in background threads (:func:`inference.dynamics.codegen.start_compile`),
the build of each dynamics library an estimation method needs: the SIMD ensemble step
(:class:`inference.dynamics.propagator.ForwardModel`) for ``"ensemble"`` / ``"es-mda"`` / ``"ies"``, the
variational step (:class:`inference.dynamics.linearization.Linearization`) for ``"linearized"``
/ ``"batch"``, the variational step with every dynamics effect for ``"diagnose"``.  The model
built later waits for the build instead of compiling again; a cached library starts nothing.
An arc long enough to be fitted in chained chunks (:data:`inference.noise.empirical.CHAIN_ARC_H`)
starts no variational build (its chunks' models have their own segment counts) but the SIMD
step, whose differenced Jacobian the chained fit uses (:meth:`ForwardModel.jacobian
<inference.dynamics.propagator.ForwardModel.jacobian>`).
"""

from __future__ import annotations

__all__ = ["start_compiles"]


def start_compiles(scenario, methods, degree: int | None = None) -> list[str]:
    """Start the background builds ``methods`` need on ``scenario``.

    Args:
        scenario: the scenario (its gravity degree and thrust segments).
        methods: iterable of ``"ensemble"``, ``"es-mda"``, ``"ies"``, ``"linearized"``, ``"batch"``,
            ``"diagnose"`` (others start nothing).
        degree: the model degree (default ``scenario.inference.gravity_degree``).

    Returns:
        The methods whose build was started.
    """
    from inference.dynamics.effects import EFFECT_NAMES
    from inference.dynamics.linearization import start_linearization_compile
    from inference.dynamics.propagator import start_forward_compile
    from inference.noise.empirical import CHAIN_ARC_H

    degree = scenario.inference.gravity_degree if degree is None else degree
    chained = scenario.maneuver.duration_s > 1.25 * CHAIN_ARC_H * 3600.0
    started = []
    for m in dict.fromkeys(methods):
        if m in ("ensemble", "es-mda", "ies"):
            ok = start_forward_compile(degree)
        elif m in ("linearized", "batch"):
            ok = start_forward_compile(degree) if chained else start_linearization_compile(scenario, degree=degree)
        elif m == "diagnose" and not chained:
            ok = start_linearization_compile(scenario, effects=EFFECT_NAMES, degree=degree)
        else:
            ok = False
        if ok:
            started.append(m)
    return started
