"""Physics of granflow: material, closures, boundary conditions and the analytic bed.

Each formula of the paper lives in exactly one function here, named with its
equation number in the docstring; every solver calls these functions. The
modules import in one direction: ``coefficients`` (J, M, the wall factors and
the effective restitution from friction, on plain numbers) and ``radial`` (the
radial distribution functions g0, with ``normal_balance`` that solves Eq. (2)
for nu under each) <- ``material`` <- ``closures`` <- ``boundary``, ``bed`` and
``dilatancy`` (the terms of the dilatant time-dependent frame), and ``incline``
(the closed forms of the uniform core of a flow down an incline).
"""

from . import bed, boundary, closures, coefficients, dilatancy, incline, normal_balance, radial
from .closures import radial_distribution
from .material import (
                       ANNULAR_PAPER,
                       B_RICHMAN_LIKELY,
                       B_RICHMAN_PRINTED,
                       CITATION,
                       EPS_RULE_NAMES,
                       G0_NAMES,
                       PLANAR_PAPER,
                       Material,
                       ModelOptions,
                       check_range,
)

__all__ = ["Material", "ModelOptions", "PLANAR_PAPER", "ANNULAR_PAPER",
           "B_RICHMAN_LIKELY", "B_RICHMAN_PRINTED", "CITATION", "check_range",
           "G0_NAMES", "EPS_RULE_NAMES", "radial_distribution",
           "coefficients", "closures", "boundary", "bed", "radial", "normal_balance", "dilatancy",
           "incline"]
