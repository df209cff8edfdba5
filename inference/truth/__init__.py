"""The high-fidelity truth (brahe): :mod:`~inference.truth.forces` (the force model and the
thrust control), :mod:`~inference.truth.simulate` (one propagation, :class:`TruthResult`),
:mod:`~inference.truth.io` (schedules in, ``simulate`` outputs out)."""
