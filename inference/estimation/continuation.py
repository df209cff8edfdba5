"""Arc continuation: the growing arcs a long fit is started on, so that it never begins
days away from the data.

A Gauss-Newton fit of seed 000's parameters (Eq. 4) from the prior centre converges on
seed 000's 16 h arc, where a thrust misjudged by one prior sigma (11.5 um/s^2) moves the
along-track position by ~50 km.  Over days the same misjudgement grows as t^2 (~56 km after
one day of a 5 um/s^2 error) and the least-squares surface is no longer convex about the
prior centre: a 48 h arc with one 24 h firing landed at a1 = 4.96 um/s^2 (true 25) with
chi^2 1.8e7.  Operational orbit determination grows the arc instead (Tapley, Schutz and Born,
"Statistical Orbit Determination", Sect. 4.7): fit the first arc, extend it with the fit as
the start, refit.  The first arc is :data:`FIRST_ARC_H` (the arc the prior-centre start is
known to converge on), each next one :data:`GROWTH` times longer, the last one every fix.

Each stage is fitted on the fixes up to its end with the rows and columns of the full arc's
measurement covariance that belong to them: the modelling error of a later step does not
move an earlier position, so the prefix of ``R`` is the prefix arc's ``R`` exactly.

Example:
    >>> import numpy as np
    >>> t = np.arange(0.0, 96 * 3600.0 + 1.0, 600.0)
    >>> [round(float(t[k - 1]) / 3600.0, 1) for k in continuation_stages(t)]
    [16.0, 32.0, 64.0, 96.0]
    >>> continuation_stages(np.arange(0.0, 16 * 3600.0 + 1.0, 600.0))     # seed 000's arc: one stage
    [97]
"""

from __future__ import annotations

import numpy as np

__all__ = ["FIRST_ARC_H", "GROWTH", "continuation_stages"]

FIRST_ARC_H = 16.0
"""Length of the first arc (h from the epoch): seed 000's arc, on which the fit from the prior
centre converges."""

GROWTH = 2.0
"""Each arc is this many times longer than the one before."""

_LAST_MARGIN = 1.25  # a stage ending within this factor of the last fix is merged into it


def continuation_stages(times_s, first_arc_h: float = FIRST_ARC_H, growth: float = GROWTH) -> list[int]:
    """The number of fixes of each arc of the continuation, the last one all of them.

    Args:
        times_s: increasing measurement times, s since the epoch.
        first_arc_h: end of the first arc, h since the epoch.
        growth: ratio of consecutive arc ends (> 1).

    Returns:
        Increasing fix counts; ``[m]`` (one stage, no continuation) when the last fix is within
        ``1.25 first_arc_h`` of the epoch.

    Raises:
        ValueError: ``first_arc_h`` not positive or ``growth`` not above 1.
    """
    t = np.asarray(times_s, dtype=float).reshape(-1)
    if not first_arc_h > 0:
        raise ValueError(f"first_arc_h: expected a positive arc length in hours, got {first_arc_h!r}")
    if not growth > 1:
        raise ValueError(f"growth: expected a ratio above 1, got {growth!r}")
    m = int(t.size)
    counts, end_s = [], first_arc_h * 3600.0
    while m and end_s * _LAST_MARGIN < t[-1]:
        k = int(np.searchsorted(t, end_s, side="right"))
        if k > (counts[-1] if counts else 0):
            counts.append(k)
        end_s *= growth
    return counts + [m]
