"""Physics of granflow: material, closures, boundary conditions and the analytic bed.

Each formula of the paper lives in exactly one function here, named with its
equation number in the docstring; every solver calls these functions. The
modules import in one direction: ``coefficients`` (J, M, the wall factors on
plain numbers) <- ``material`` <- ``closures`` <- ``boundary``, ``bed`` and
``dilatancy`` (the terms of the dilatant time-dependent frame).
"""

from . import bed, boundary, closures, coefficients, dilatancy
from .material import (
                       ANNULAR_PAPER,
                       B_RICHMAN_LIKELY,
                       B_RICHMAN_PRINTED,
                       CITATION,
                       PLANAR_PAPER,
                       Material,
                       ModelOptions,
                       check_range,
)

__all__ = ["Material", "ModelOptions", "PLANAR_PAPER", "ANNULAR_PAPER",
           "B_RICHMAN_LIKELY", "B_RICHMAN_PRINTED", "CITATION", "check_range",
           "coefficients", "closures", "boundary", "bed", "dilatancy"]
