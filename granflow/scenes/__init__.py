"""Scenes: the two flow configurations of the paper."""

from .base import Scene, Units
from .planar import Planar
from .annular import Annular

__all__ = ["Scene", "Units", "Planar", "Annular"]
