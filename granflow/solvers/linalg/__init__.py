"""Linear algebra of the solvers and the studies: rightmost eigenvalues, finite-difference Jacobians.

It imports nothing of granflow's above :mod:`granflow.physics`, so that both
the sharp-interface stability (:mod:`granflow.solvers.sharp`) and the studies
(:mod:`granflow.studies`) can use it without importing upward.
"""

from .eigen import DENSE_LIMIT, EigenResult, blas_threads, rightmost_eigenvalues
from .eigen_near import nearest_eigenvalues
from .fd_jacobian import central_jacobian, column_colours

__all__ = ["EigenResult", "rightmost_eigenvalues", "nearest_eigenvalues", "blas_threads", "DENSE_LIMIT",
           "central_jacobian", "column_colours"]
