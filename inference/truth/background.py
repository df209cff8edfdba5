"""Brahe truths simulated in a worker process while the caller goes on.

A truth of seed 000's 16 h arc takes brahe 1-2 s on one core; ``thrust-oed demo`` and
``verify`` need two of them and, meanwhile, leave a core idle (the schedule's IPOPT solve is
single-threaded).  :func:`simulate_in_background` starts :func:`~inference.truth.simulate.simulate_truth`
in one forked worker process and returns a :class:`concurrent.futures.Future`; its ``result()``
is the truth, or raises the simulation's own error.  Where fork is not the platform's safe
start method (anything but Linux) the truth is simulated at once and the future is complete.
"""

from __future__ import annotations

import multiprocessing
import sys
import warnings
from concurrent.futures import Future, ProcessPoolExecutor

__all__ = ["simulate_in_background"]

_POOL: ProcessPoolExecutor | None = None


def _pool() -> ProcessPoolExecutor:
    global _POOL
    if _POOL is None:
        _POOL = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("fork"))
    return _POOL


def simulate_in_background(scenario, **kwargs) -> Future:
    """``simulate_truth(scenario, **kwargs)`` in a worker process.

    Args:
        scenario: the :class:`oed.scenario.Scenario` (picklable).
        **kwargs: keywords of :func:`inference.truth.simulate.simulate_truth`.

    Returns:
        A future whose ``result()`` is the :class:`~inference.truth.simulate.TruthData`.
    """
    from inference.truth.simulate import simulate_truth

    if not sys.platform.startswith("linux"):
        done: Future = Future()
        try:
            done.set_result(simulate_truth(scenario, **kwargs))
        except Exception as exc:  # the caller's result() raises it, as the worker's would
            done.set_exception(exc)
        return done
    with warnings.catch_warnings():
        # the worker runs brahe only and takes no lock another thread of this process may hold
        warnings.filterwarnings("ignore", message=".*use of fork\\(\\) may lead to deadlocks.*",
                                category=DeprecationWarning)
        return _pool().submit(simulate_truth, scenario, **kwargs)
