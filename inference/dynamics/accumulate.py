"""A step function run over many steps in pieces: CasADi's ``mapaccum`` cut into towers of at
most :data:`PIECE_STEPS` steps, the accumulators fed from one piece to the next.

``Function.mapaccum(N)`` builds a tower of nested unrolled loops of ``base`` (10) iterations; the
construction costs ~0.02 s up to 999 steps, ~0.3 s up to 9999 and 3.5-5 s from 10^4 steps on (one
more level of the tower; measured with CasADi 3.8 on the variational step of
:mod:`inference.dynamics.linearization`, whose week of 60 s steps is 10^4 steps).  The pieces
evaluate the same step on the same inputs in the same order, so the result is the one
``mapaccum`` over all the steps gives, bit for bit.

Example:
    >>> import casadi as ca
    >>> x, u = ca.SX.sym("x"), ca.SX.sym("u")
    >>> step = ca.Function("step", [x, u], [x + u, x * u])
    >>> acc = PiecewiseAccumulator(step, "steps", 1200, 1)
    >>> X, Y = acc(1.0, np.ones((1, 1200)))
    >>> float(X[0, -1]), X.shape
    (1201.0, (1, 1200))
"""

from __future__ import annotations

import casadi as ca
import numpy as np

__all__ = ["PIECE_STEPS", "PiecewiseAccumulator"]

PIECE_STEPS = 512
"""The most steps one ``mapaccum`` tower holds (three levels of the default base 10)."""


class PiecewiseAccumulator:
    """``F(x_0.., U..) -> (X.., Y..)`` like ``step.mapaccum(name, n_steps, n_accum)``, in pieces.

    Args:
        step: the CasADi step function (its first ``n_accum`` inputs and outputs accumulated).
        name: the name of the pieces.
        n_steps: the number of steps, >= 1.
        n_accum: how many leading inputs and outputs are accumulators.

    The inputs with ``n_steps`` columns are cut along with the steps; the others (one column:
    constants of every step) go to every piece.  The outputs are numpy arrays with ``n_steps``
    columns.
    """

    def __init__(self, step, name: str, n_steps: int, n_accum: int):
        n = int(n_steps)
        if n < 1:
            raise ValueError(f"n_steps: expected at least one step, got {n_steps!r}")
        self.step, self.name, self.n_steps, self.n_accum = step, name, n, int(n_accum)
        self._towers: dict = {}
        self._cuts = list(range(0, n, PIECE_STEPS)) + [n]
        for a, b in zip(self._cuts[:-1], self._cuts[1:]):
            self._tower(b - a)

    def _tower(self, n: int):
        if n not in self._towers:
            self._towers[n] = self.step.mapaccum(f"{self.name}_{n}", n, self.n_accum)
        return self._towers[n]

    def __call__(self, *args):
        acc = [ca.DM(a) for a in args[:self.n_accum]]
        rest = [ca.DM(a) for a in args[self.n_accum:]]
        per_step = [r.size2() == self.n_steps and self.n_steps > 1 for r in rest]
        pieces = []
        for a, b in zip(self._cuts[:-1], self._cuts[1:]):
            out = self._tower(b - a)(*acc, *[r[:, a:b] if s else r for r, s in zip(rest, per_step)])
            out = [out] if isinstance(out, ca.DM) else list(out)
            pieces.append([np.asarray(o) for o in out])
            acc = [o[:, -1:] for o in out[:self.n_accum]]
        return tuple(np.hstack([p[i] for p in pieces]) for i in range(len(pieces[0])))
