"""Sweeps of independent points over any executor, written point by point and resumable.

:func:`sweep` (in :mod:`.sweep`) runs the points; the file formats, the
identity of a point and the atomic file helpers are in :mod:`.io`.
"""

from .sweep import SerialExecutor, SweepResult, grid, read_sweep, sweep

__all__ = ["sweep", "read_sweep", "SweepResult", "SerialExecutor", "grid"]
