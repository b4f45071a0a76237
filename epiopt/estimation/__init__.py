"""Epipole estimation from apparent contours (the paper's Section 4).

The estimators take corresponding closed contours of the same objects in an actual
view (a) and a desired view (d), with the principal point, and return an
:class:`EstimationResult` (epipoles, inverse displacements ``rho = 1 / de``, the
symmetry measures ``m_a``, ``m_s``, every start's outcome, the distinct minima and an
ambiguity flag).

=============================  ========================================================
:class:`EpipoleEstimator`      IPOPT NLPs built once per structure: the default form
                               (homogeneous epipoles, well conditioned at the goal;
                               general, calibrated and symmetric variants,
                               :mod:`~epiopt.estimation.nlp`) and the paper's Eq. (9)
                               and Eq. (11) forms in ``w`` (:mod:`~.paper`)
:func:`grid_search`            the grid-search baseline on polygon contours (:mod:`~.grid`)
:func:`estimate_horizon`       the horizon row ``v0`` from the two views, by profiling an
                               estimator's residual over it (:mod:`~.horizon`);
                               :func:`estimate_principal_column` the column ``u0`` (the
                               symmetric variant) the same way
:class:`Prior`                 prior knowledge that chooses among ambiguous minima
=============================  ========================================================

The default form (:mod:`~epiopt.estimation.nlp`) writes each epipole as the
homogeneous horizon point ``(cos t, 0, sin t)`` (``tan t = L rho``): the epipole at
infinity (the goal, where the paper's ``w`` diverges) and at the principal point
(aligned cameras, where ``rho`` diverges) are both ordinary points.

How many objects each variant needs is in :mod:`epiopt.estimation.inputs`: general
(uncalibrated) 2, calibrated 1 (ambiguous: several exact roots), symmetric 1; a sphere
counts for less than a general object (one condition instead of two), so two spheres,
or the paper's football and ball, often leave a second exact solution, which is
reported as ambiguity.

Modules, down the road of a solve: :mod:`~.options` (:class:`EstimatorOptions`),
:mod:`~.inputs` (checks, identifiability), :mod:`~.views` (the two views of a solve
prepared once), :mod:`~.charts` (the epipole angle chart
``tan t = L rho`` and the scale ``L``), :mod:`~.labels` (polygon tangents on grids of
epipoles and the label objective), :mod:`~.starts` (the IPOPT starts from a coarse
grid), :mod:`~.tangency` (tangency points on the splines: Newton refinement and the
outer-tangent check), :mod:`~.nlp`, :mod:`~.paper` and :mod:`~.problem` (the NLPs and
their solvers), :mod:`~.solvers` (the solvers compiled and cached on disk; the solver
table), :mod:`~.selection` (distinct minima, ambiguity, priors),
:mod:`~.result` (the records), :mod:`~.estimator` and :mod:`~.grid` (the two
estimators), :mod:`~.horizon` (one intrinsic from the views), :mod:`~.plotting` (figures
of a result).
"""

from __future__ import annotations

from .estimator import METHODS, EpipoleEstimator
from .grid import grid_search
from .horizon import HorizonEstimate, PrincipalEstimate, estimate_horizon, estimate_principal_column
from .inputs import MIN_OBJECTS, UNKNOWNS
from .options import EstimatorOptions
from .problem import BUILD_COUNTS
from .result import EstimationResult, Minimum, Prior, StartOutcome

__all__ = [
    "BUILD_COUNTS",
    "METHODS",
    "MIN_OBJECTS",
    "UNKNOWNS",
    "EpipoleEstimator",
    "EstimationResult",
    "EstimatorOptions",
    "HorizonEstimate",
    "Minimum",
    "Prior",
    "PrincipalEstimate",
    "StartOutcome",
    "estimate_horizon",
    "estimate_principal_column",
    "grid_search",
]
