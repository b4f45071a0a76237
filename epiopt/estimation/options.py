"""Settings of the epipole estimators (:class:`EstimatorOptions`).

One record read by :class:`~epiopt.estimation.estimator.EpipoleEstimator` (starts,
IPOPT, acceptance and ambiguity thresholds) and by
:func:`~epiopt.estimation.grid.grid_search` (the grid's resolution and acceptance);
both import it from here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import EstimationError

__all__ = ["EstimatorOptions"]


@dataclass(frozen=True)
class EstimatorOptions:
    """Settings of :class:`EpipoleEstimator` (every field has a working default)."""

    n_starts: int = 6
    """Largest number of IPOPT starts of a cold solve (distinct grid candidates)."""
    start_separation_deg: float = 3.0
    """Smallest distance (degrees of epipole direction, in one view at least) between
    two starts of a cold solve."""
    start_grid: int = 48
    """Epipole directions per view of the coarse start grid (``start_grid - 1``
    values of ``psi`` in (0, 180) degrees, 90 included: the epipole at infinity)."""
    n_samples: int = 96
    """Polygon samples per contour for the start grid and the solution checks."""
    newton_steps: int = 3
    """Newton steps on the tangency condition that refine a start's tangency points."""
    max_iter: int = 100
    """IPOPT iteration limit of a cold start."""
    warm_max_iter: int = 30
    """Iteration limit of a warm start (SQP, then IPOPT)."""
    warm_sqp: bool = True
    """Warm starts of the default form run CasADi's exact-Hessian SQP method first (no
    IPOPT set-up per call: about four times faster), then IPOPT's warm start if it
    does not converge (:mod:`epiopt.estimation.problem`)."""
    compiled: bool | None = None
    """Solvers with compiled NLP functions (:mod:`epiopt.estimation.solvers`): C code
    generated once per NLP structure, compiled with the system's C compiler (seconds, the
    first time) and cached on disk (``$EPIOPT_CACHE``, else ``~/.cache/epiopt``); the
    same iterates, about twice as fast a warm solve. Falls back to the uncompiled solvers,
    with one warning, where there is no compiler. None (the default): on when the
    environment variable ``EPIOPT_COMPILE`` is ``1`` (``true``, ``yes``, ``on``), else
    off."""
    cold_sqp: bool = False
    """Cold starts of the default form run the SQP solver first too, IPOPT where it does
    not converge (the solver table, ``experiments/bench_solvers.py``: the SQP fails on
    about a fifth of the grid starts, and is three to five times faster where it
    converges). Off by default: where both converge from a start they may reach
    different minima, so the estimates are not bit-compatible with IPOPT's."""
    tol: float = 1e-10
    """IPOPT convergence tolerance."""
    ipopt: dict = field(default_factory=dict)
    """Extra IPOPT options (``{"linear_solver": "mumps"}``...), for every solver."""
    kappa_sign: int = 1
    """Sign of the label scale ``kappa = p = r_act / r_des``: +1 when the optical axes
    meet in front of both cameras (every configuration of the paper), -1 when they
    meet behind one of them, 0 to try both (twice the candidates)."""
    max_objective: float = 1e-4
    """Largest objective of a usable estimate, default form (``1 - cos`` of the angle
    between the label vectors; 1e-4 is a label mismatch of about 1.4 %). Larger means
    the contours do not satisfy the epipolar geometry: wrong correspondence, wrong
    variant, or bad contours."""
    paper_max_rms_px: float = 1.0
    """Largest RMS distance (pixels) per cost term of a usable estimate, paper forms."""
    distinct_deg: float = 0.5
    """Solutions whose epipole directions agree within this angle (degrees) in both
    views are the same minimum."""
    ambiguity_factor: float = 10.0
    """Grid search only (its objective is not weighted by the contour noise): a second
    minimum with an objective within this factor of the best is ambiguity."""
    ambiguity_level: float = 0.99
    """Level of the chi-square test that tells minima apart (NLP and paper forms): a
    minimum whose weighted residual ``chi2`` exceeds the best one's by less than the
    ``ambiguity_level`` quantile of a chi-square law with one degree of freedom is not
    significantly worse, and makes the estimate ambiguous
    (:mod:`epiopt.estimation.uncertainty`)."""
    ambiguity_margin: float = 4.0
    """Factor on the chi-square quantile of the ambiguity test: the contour noise model is
    known to within a factor of about 2 (its systematic part varies with the view), so two
    minima whose ``chi2`` differ by less than ``margin`` times the quantile are not told
    apart (a mirror-symmetric scene's two solutions differ by up to about 12 on rendered
    images)."""
    fit_level: float = 1.0 - 1e-9
    """Goodness of fit: the best minimum's ``chi2`` above this quantile of its
    chi-square law (``2 K - p`` degrees of freedom) means the contours do not fit a
    planar motion within their noise, and the estimate fails. Below it, a ``chi2``
    larger than its degrees of freedom scales the covariance up by ``chi2 / dof`` (the
    contour errors are larger than the noise model says; their tails are heavier than
    a normal law's, hence the extreme level)."""
    noise_floor_px: float = 1e-4
    """Smallest contour noise (pixels) of the weights and the uncertainty (a spline that
    fits its points to rounding still has this much). A spline's own
    :attr:`~epiopt.contours.ClosedBSpline.noise_floor_px` raises it for that contour: the
    image pipelines set the extractor's error there
    (:data:`epiopt.imaging.EDGE_NOISE_PX`)."""
    noise_factor: float = 0.7
    """Contour noise as a multiple of a fit's RMS residual
    (:func:`epiopt.estimation.uncertainty.contour_noise`): the errors of contour points
    found on a smoothed image are correlated and partly systematic, so the fitted curve
    is about as far from the true contour as the points are from the curve."""
    max_std_deg: float = 2.0
    """Largest first-order standard deviation (degrees) of a baseline direction in either
    view of a usable estimate: a minimum the contours determine more loosely is reported
    with ``success = False`` (the images do not decide where the epipole is); ``inf``:
    no limit."""
    accept_ambiguous: bool = False
    """Return the best candidate of an ambiguous estimate with ``success = True`` (still
    flagged ``ambiguous``, every candidate in the result) instead of failing; likewise
    an estimate whose fit has no spare condition (0 degrees of freedom: one object
    calibrated without inner tangencies), which otherwise fails, since a wrong solution
    fits such contours as exactly as the truth."""
    check_fit: bool = True
    """Fail an estimate whose best minimum does not fit within the noise (``fit_level``)."""
    refuse_identical_views: bool = True
    """Refuse views that are identical within the noise (``identical_views_sigma``)."""
    identical_views_sigma: float = 3.0
    """Views whose contours coincide within this many noise standard deviations are
    refused as identical (no measurable baseline)."""
    objective_floor: float = 1e-12
    """Objectives below this (default form) count as equal when judging ambiguity."""
    paper_objective_floor_px2: float = 1e-4
    """The same for the paper forms, pixels squared."""
    horizon_symmetry_tol: float = 0.01
    """A contour whose mirror image about the horizon lies within this fraction of
    its size is symmetric about the horizon (counts as one equation, see
    :mod:`epiopt.estimation.inputs`)."""
    support_tol: float = 2e-3
    """Tolerance (fraction of the contour size) of the outer-tangent check."""
    inner_tangencies: bool = True
    """Use the inner epipolar tangencies of non-convex contours as well as the outer ones
    (:meth:`~epiopt.estimation.tangency.ContourSet.pencil_extrema`: found at each start,
    corresponded by their order in the pencil, their parameters NLP unknowns). Convex
    contours have none, and give the same estimate either way."""
    inner_samples: int = 512
    """Samples per contour of the search for inner tangencies at a start."""
    inner_min_depth_px: float = 1.0
    """Smallest depth (pixels) of a concavity whose two inner tangencies are used: the
    distance from one tangency point to the other's line through the epipole. Shallower
    extrema of the pencil coordinate are spline wiggles, not evidence."""
    inner_match_deg: float = 2.0
    """Contours whose inner tangencies differ in number between the views: largest
    distance (degrees of pencil angle, at the start) between a tangency mapped by the
    start's pencil map and the one it is matched to."""
    inner_outlier_sigma: float = 3.0
    """Inner tangency pairs whose weighted residual (:mod:`.uncertainty`) at a solution
    exceeds this many standard deviations are not corresponding tangencies (a concavity
    seen in one view only, a T-junction of the silhouette): the solution is found again
    without them, and with every pair that fits there (a consensus of the tangencies)."""
    inner_min_support: int = 3
    """Fewest inner tangency pairs that let a minimum rule out minima with fewer."""
    inner_margin: int = 2
    """... and by how many it must exceed each of theirs (fewer: not decided). Pairs can fit
    by chance at a wrong minimum, where the solution moves to fit them."""
    inner_fit_level: float = 0.999
    """Minima whose residuals include different numbers of inner tangencies: one that
    fits its own within the noise (``chi2`` below this quantile of its chi-square law)
    rules out those with fewer (:func:`~epiopt.estimation.selection.choose`)."""
    scale: float | None = None
    """Pixel scale ``L`` of the scaled unknowns ``r = L rho``; None: the focal length
    when given, else ``2 max(u0, v0)`` (the image size for a central principal point),
    at least the contours' extent."""
    paper_w_max_factor: float = 1e3
    """Paper forms: a start at infinity (``rho = 0``) becomes ``w = factor * L``."""
    grid_resolution: float = 0.25
    """Resolution (degrees of epipole direction) of ``method="grid"``."""
    grid_samples: int = 256
    """Polygon samples per contour of ``method="grid"``."""
    grid_max_objective: float = 1e-2
    """Largest objective of a usable grid-search estimate (the best cell is up to half
    a resolution step from the minimum, where the objective is larger)."""

    def __post_init__(self) -> None:
        ints = ("n_starts", "start_grid", "n_samples", "max_iter", "warm_max_iter",
                "grid_samples", "inner_samples",
                "inner_min_support", "inner_margin")
        for name in ints:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise EstimationError(f"EstimatorOptions.{name} must be a positive integer, "
                                      f"got {v!r}")
        if self.start_grid < 4 or self.n_samples < 8:
            raise EstimationError("EstimatorOptions: start_grid >= 4 and n_samples >= 8 needed")
        if self.kappa_sign not in (1, -1, 0):
            raise EstimationError(f"EstimatorOptions.kappa_sign must be +1, -1 or 0, got "
                                  f"{self.kappa_sign!r}")
        for name in ("ambiguity_level", "fit_level", "inner_fit_level"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0 < v < 1):
                raise EstimationError(f"EstimatorOptions.{name} must be a probability in "
                                      f"(0, 1), got {v!r}")
        if self.compiled is not None and not isinstance(self.compiled, bool):
            raise EstimationError(f"EstimatorOptions.compiled must be a bool or None, got "
                                  f"{self.compiled!r}")
        for name in ("accept_ambiguous", "check_fit", "refuse_identical_views", "cold_sqp",
                     "inner_tangencies"):
            if not isinstance(getattr(self, name), bool):
                raise EstimationError(f"EstimatorOptions.{name} must be a bool")
        for name in ("tol", "max_objective", "paper_max_rms_px", "distinct_deg",
                     "ambiguity_factor", "objective_floor", "start_separation_deg",
                     "noise_floor_px", "noise_factor", "identical_views_sigma",
                     "ambiguity_margin",
                     "paper_objective_floor_px2", "grid_max_objective",
                     "horizon_symmetry_tol", "support_tol", "paper_w_max_factor",
                     "grid_resolution", "inner_min_depth_px", "inner_match_deg",
                     "inner_outlier_sigma"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise EstimationError(f"EstimatorOptions.{name} must be a positive number, "
                                      f"got {v!r}")
        if not (isinstance(self.max_std_deg, (int, float)) and self.max_std_deg > 0):
            raise EstimationError(f"EstimatorOptions.max_std_deg must be a positive number "
                                  f"(inf: no limit), got {self.max_std_deg!r}")
        if self.scale is not None and not (math.isfinite(self.scale) and self.scale > 0):
            raise EstimationError(f"EstimatorOptions.scale must be positive, got {self.scale}")
        if not isinstance(self.ipopt, dict):
            raise EstimationError("EstimatorOptions.ipopt must be a dict of IPOPT options")
