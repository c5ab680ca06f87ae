"""Scenes: the two flow configurations of the paper, the incline, and the boundaries scenes are made of.

:data:`SCENES` maps a scene's ``kind`` to its class (the command line's scene
argument); a new scene is a module of this package and one entry there.
"""

from .annular import Annular
from .base import Scene, Units
from .boundaries import (
    Boundary,
    BumpyWall,
    ErodibleBed,
    FixedBumpyWall,
    FreeSurface,
    MovingBumpyWall,
)
from .inclined import Inclined
from .planar import Planar

#: Scene name -> scene class.
SCENES = {cls.kind: cls for cls in (Planar, Annular, Inclined)}

__all__ = ["Scene", "Units", "Planar", "Annular", "Inclined", "SCENES", "Boundary", "BumpyWall",
           "MovingBumpyWall", "FixedBumpyWall", "ErodibleBed", "FreeSurface"]
