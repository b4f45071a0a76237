"""The horizon row ``v0`` (or the principal column ``u0``) estimated from the two views.

Self-calibration of one intrinsic.

The camera is upright and moves on a plane, so both centres are at the same height and
both epipoles lie on the horizon row ``v = v0`` of their images. The estimators place
the epipoles there (``(cos t, 0, sin t)`` in the camera frame about the principal point
given), so an error in the ``v0`` a user gives tilts every epipolar line that passes
through the epipole and the tangents of the two views no longer correspond: on the
general experiment's first frame a ``v0`` off by 2 px moves the uncalibrated estimate
by more than 10 deg (``tests/test_horizon.py``), while the same error in ``u0`` moves it by
``du / fu`` rad, the yaw that a shifted ``u0`` stands for.

The shift is visible: the best minimum's weighted residual ``chi2`` rises with the
distance of the ``v0`` used from the true one (the two views carry four conditions per
pair of objects; the general variant uses three of them). :func:`estimate_horizon`
profiles that residual over ``v0`` (the estimator re-solved at each row: a coarse
scan, then a bounded scalar search, :func:`scipy.optimize.minimize_scalar`, warm-started
from the scan's best) and takes its minimum; the standard deviation comes from the
profile's curvature there (a central difference along the same minimum,
``delta chi2 = 1``, scaled up by ``chi2 / dof`` when the fit is worse than its noise).
With the general and calibrated variants ``u0`` is not estimated: a shift of ``u0`` is,
to first order, a yaw of the camera on the robot, which two views of the same objects
cannot tell from the motion.

The symmetric variant (Eq. (9): both cameras on a circle about the point their optical
axes meet at, ``rho_d = -rho_a``) does tell it: the two views' epipolar pencils are
then mirror images of each other about the principal column (epipoles at ``u0 + w`` and
``u0 - w``, corresponding epipolar lines of opposite slopes), so a shifted ``u0`` breaks
the symmetry the fit assumes. :func:`estimate_principal_column` profiles the symmetric
fit's residual over ``u0`` as :func:`estimate_horizon` does over ``v0``. With one object
the symmetric fit has one redundant condition and the column takes it: the column is
the root of an exactly determined system (its ``chi2`` about 0, no test of the fit
left), found in the search window about the given column; its standard deviation comes
from the profile's curvature as for the row. On the paper's circular experiment
(``tests/test_horizon.py``, exact contours) a ``u0`` 5 px off turns the symmetric
estimate of the start (60 deg) to the wrong sign; at the column estimated there it is
within 0.05 deg of the truth.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize_scalar

from ..errors import EstimationError

__all__ = ["CURVATURE_STEP_PX", "SCAN_STEP_PX", "SEARCH_PX", "XTOL_PX", "HorizonEstimate",
           "PrincipalEstimate", "estimate_horizon", "estimate_principal_column"]

#: The rows (columns) scanned each side of the given ``v0`` (``u0``), px, and the scan's
#: step, px.
SEARCH_PX, SCAN_STEP_PX = 8.0, 1.0

#: The bounded search stops at this width (px).
XTOL_PX = 0.01

#: The step of the central difference that gives the profile's curvature at its minimum
#: (px): ``delta chi2 = 1`` there is the standard deviation.
CURVATURE_STEP_PX = 0.1


@dataclass
class PrincipalEstimate:
    """One coordinate of the principal point estimated from two views
    (:func:`estimate_horizon`: the row ``v0``; :func:`estimate_principal_column`: the
    column ``u0``).

    Attributes
    ----------
    axis : str
        ``"v"`` (the horizon row) or ``"u"`` (the principal column).
    value : float
        The estimated coordinate, pixels (the given one when ``success`` is false); also
        ``v0`` (or ``u0``), by the axis's name.
    std_px : float
        Its first-order standard deviation, pixels (NaN when not determined).
    given : float
        The coordinate the caller gave, pixels; also ``v0_given`` (``u0_given``).
    chi2, chi2_given : float
        The best minimum's weighted residual at ``value`` and at ``given``.
    dof : int
        Degrees of freedom of ``chi2`` with the coordinate estimated (the estimator's
        less one).
    success : bool
        Whether ``value`` can be used: a minimum inside the searched range, with a
        positive curvature of the profile.
    reason : str
        Why not ("" otherwise).
    profile : list of (float, float)
        Every ``(coordinate, chi2)`` evaluated, in order.
    time_s : float
        Wall time, seconds.
    """

    axis: str
    value: float
    std_px: float
    given: float
    chi2: float
    chi2_given: float
    dof: int
    success: bool
    reason: str = ""
    profile: list = field(default_factory=list)
    time_s: float = 0.0

    def _of(self, axis: str, name: str) -> float:
        if self.axis != axis:
            raise AttributeError(f"this estimate is of {self.axis}0, not {axis}0")
        return getattr(self, name)

    @property
    def v0(self) -> float:
        return self._of("v", "value")

    @property
    def v0_given(self) -> float:
        return self._of("v", "given")

    @property
    def u0(self) -> float:
        return self._of("u", "value")

    @property
    def u0_given(self) -> float:
        return self._of("u", "given")

    def to_dict(self) -> dict:
        """JSON-ready fields (the profile as two lists), the coordinate named by its axis
        (``v0``, ``v0_given``, ``profile_v0``; ``u0``, ...)."""
        at, chi2 = (list(c) for c in zip(*self.profile)) if self.profile else ([], [])
        name = f"{self.axis}0"
        return {"axis": self.axis, name: self.value, "std_px": self.std_px,
                f"{name}_given": self.given, "chi2": self.chi2,
                "chi2_given": self.chi2_given, "dof": self.dof, "success": self.success,
                "reason": self.reason, f"profile_{name}": at, "profile_chi2": chi2,
                "time_s": self.time_s}


#: The horizon row's estimate (:func:`estimate_horizon`): a :class:`PrincipalEstimate`
#: of axis ``"v"``.
HorizonEstimate = PrincipalEstimate


def _relaxed(estimator):
    """A shallow copy of ``estimator`` that returns its best minimum whatever its verdict
    (the profile needs the residual of rows that do not fit). It shares the problems
    already built (``copy.copy`` would drop them, as for another process)."""
    opts = dataclasses.replace(estimator.options, accept_ambiguous=True, check_fit=False,
                               max_std_deg=math.inf)
    twin = type(estimator).__new__(type(estimator))
    twin.__dict__.update(estimator.__dict__)
    twin.options = opts
    return twin


def estimate_horizon(estimator, splines_a, splines_d, principal_point, *,
                     focal: float | None = None, search_px: float = SEARCH_PX,
                     step_px: float = SCAN_STEP_PX, image_shapes=None) -> PrincipalEstimate:
    """Estimate the horizon row ``v0`` from corresponding contours of two views.

    Parameters
    ----------
    estimator : EpipoleEstimator
        The estimator to profile (its variant and options; the verdicts that would fail
        a row that does not fit are relaxed for the profile only).
    splines_a, splines_d, principal_point, focal, image_shapes
        As for :meth:`EpipoleEstimator.solve`; ``principal_point[1]`` is the centre of
        the rows searched.
    search_px, step_px : float
        The rows searched each side of the given one, and the coarse scan's step, pixels.

    Returns
    -------
    PrincipalEstimate
        Of axis ``"v"``; ``success`` false, with the given row and a reason, when the
        estimator's fit has no redundant condition for the row, or the profile has no
        interior minimum or is flat there (the views do not determine the row).

    Raises
    ------
    EstimationError
        for a non-positive search width or step, or a principal point that is not two
        finite numbers.
    """
    return _estimate_coordinate("v", estimator, splines_a, splines_d, principal_point,
                                focal=focal, search_px=search_px, step_px=step_px,
                                image_shapes=image_shapes, need_redundancy=True)


def estimate_principal_column(estimator, splines_a, splines_d, principal_point, *,
                              search_px: float = SEARCH_PX, step_px: float = SCAN_STEP_PX,
                              image_shapes=None) -> PrincipalEstimate:
    """Estimate the principal column ``u0`` from corresponding contours of two views
    taken on a circle (the symmetric variant, Eq. (9); module docstring).

    ``estimator`` must be symmetric (``EpipoleEstimator(..., symmetric=True)``): the
    other variants absorb a shifted column as a yaw. The column may take the fit's only
    redundant condition (one object): it is then the root of an exactly determined
    system. The other arguments and the result are as for :func:`estimate_horizon`, of
    axis ``"u"``, with columns for rows.

    Raises
    ------
    EstimationError
        for an estimator that is not symmetric, and the input errors of
        :func:`estimate_horizon`.
    """
    if not getattr(estimator, "symmetric", False):
        raise EstimationError("the principal column is estimated with the symmetric "
                              "variant only (EpipoleEstimator(..., symmetric=True)): the "
                              "general and calibrated variants take a shifted u0 for a yaw")
    return _estimate_coordinate("u", estimator, splines_a, splines_d, principal_point,
                                focal=None, search_px=search_px, step_px=step_px,
                                image_shapes=image_shapes, need_redundancy=False)


def _estimate_coordinate(axis, estimator, splines_a, splines_d, principal_point, *, focal,
                         search_px, step_px, image_shapes,
                         need_redundancy: bool) -> PrincipalEstimate:
    """The profile of the best minimum's ``chi2`` over one coordinate of the principal
    point (``axis`` ``"u"`` or ``"v"``): a coarse scan, then a bounded scalar search."""
    t0 = time.perf_counter()
    try:
        u0, v0 = (float(c) for c in principal_point)
    except (TypeError, ValueError):
        raise EstimationError("principal_point must be two numbers (u0, v0)") from None
    if not (math.isfinite(u0) and math.isfinite(v0)):
        raise EstimationError(f"principal_point must be finite, got {principal_point!r}")
    if not (search_px > 0 and step_px > 0 and math.isfinite(search_px)):
        raise EstimationError("search_px and step_px must be positive and finite")
    est = _relaxed(estimator)
    given = v0 if axis == "v" else u0
    what = "row" if axis == "v" else "column"
    profile: list[tuple[float, float]] = []
    results: dict[float, object] = {}

    def chi2_at(x: float, warm=None) -> float:
        pp = (u0, x) if axis == "v" else (x, v0)
        res = est.solve(splines_a, splines_d, pp, focal=focal, warm_start=warm,
                        image_shapes=image_shapes)
        c = float(res.chi2) if res.success and math.isfinite(res.chi2) else math.inf
        profile.append((float(x), c))
        results[float(x)] = res
        return c

    chi2_given = chi2_at(given)
    dof = int(getattr(results[given], "dof", 0)) - 1

    def failed(reason: str) -> PrincipalEstimate:
        return PrincipalEstimate(axis, given, math.nan, given, chi2_given, chi2_given, dof,
                                 False, reason, profile, time.perf_counter() - t0)

    if dof < (1 if need_redundancy else 0):
        return failed(f"these views leave no redundant condition for the {what} "
                      f"({dof + 1} degree(s) of freedom of the fit, none once the {what} "
                      "is estimated): it needs more objects or the calibrated variant")
    n = int(math.floor(search_px / step_px))
    xs = given + step_px * np.arange(-n, n + 1)
    scan = [chi2_given if i == n else chi2_at(float(x)) for i, x in enumerate(xs)]
    k = int(np.argmin(scan))
    if not math.isfinite(scan[k]):
        return failed(f"no {what} of the search gave an estimate")
    if k in (0, len(xs) - 1):
        return failed(f"the residual is least at the edge of the {what}s searched "
                      f"({axis}0 = {xs[k]:.1f} px, {search_px:g} px from the given {what})")
    warm = results[float(xs[k])]
    best = minimize_scalar(lambda x: chi2_at(x, warm), method="bounded",
                           bounds=(xs[k - 1], xs[k + 1]), options={"xatol": XTOL_PX})
    x_hat = float(best.x)
    c_hat = float(best.fun)
    if not math.isfinite(c_hat):
        return failed("the refined search lost the minimum")
    # the profile's curvature at x_hat, by a central difference along the minimum found
    # there (warm starts: the scan's cold solves may sit on another minimum's branch)
    at = results.get(x_hat, warm)
    h = CURVATURE_STEP_PX
    curv = (chi2_at(x_hat - h, at) + chi2_at(x_hat + h, at) - 2.0 * c_hat) / (2.0 * h * h)
    std = math.nan
    if math.isfinite(curv) and curv > 0:
        var = 1.0 / curv
        if dof > 0 and c_hat > dof:
            var *= c_hat / dof
        std = math.sqrt(var)
    if not math.isfinite(std):
        return failed(f"the residual profile is flat about its minimum: these views do "
                      f"not determine the {'horizon row' if axis == 'v' else 'column'}")
    return PrincipalEstimate(axis, x_hat, std, given, c_hat, chi2_given, dof, True, "",
                             profile, time.perf_counter() - t0)
