"""Boundaries of a scene: how its walls are driven.

This module is the single home of the names that describe the boundaries of a
scene; every solver and study imports them from here.
"""

from __future__ import annotations

__all__ = ["DRIVES"]

#: Ways of driving the moving wall: at a prescribed velocity V (the paper's
#: case) or by a prescribed shear stress S (a slider pulled by a given force).
DRIVES = ("velocity", "stress")
