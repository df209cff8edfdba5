"""Sub-commands of ``thrust-oed`` provided by the inference package.

Each ``add_*`` function declares its arguments; the handler imports the heavy modules
only when the command runs.
"""

from __future__ import annotations


def register(sub) -> None:
    """Add this package's sub-commands to the ``thrust-oed`` parser."""
    # simulate, infer and calibrate are added here (issue 3)
    return None
