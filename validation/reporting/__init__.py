"""The validation report of granflow, one module per section.

``python validation/report.py`` runs :func:`reporting.build.main`; the
sections are ``header``, ``profiles`` (Figs. 2, 9), ``planar`` (Figs. 3-6),
``siavoshi`` (Fig. 7), ``annular`` (Figs. 10, 11), ``claims``, ``variants``,
``convergence`` and ``external`` (with ``benchmarks``: the results files of the
other validation scripts); ``curves`` traces the branches with
``granflow.branch`` and ``build`` assembles the report.
"""

from .build import PRODUCERS, Built, build, main, run_producers, run_section
from .claims import Claim
from .common import MARKS, Page

__all__ = ["build", "main", "run_producers", "run_section", "Built", "Claim", "MARKS", "Page",
           "PRODUCERS"]
