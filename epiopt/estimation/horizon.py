"""The horizon row ``v0`` estimated from the two views (self-calibration of one intrinsic).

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
scan, then a bounded scalar search, :func:`scipy.optimize.minimize_scalar`) and takes
its minimum; the standard deviation comes from the profile's curvature
(``delta chi2 = 1``, scaled up by ``chi2 / dof`` when the fit is worse than its noise).
``u0`` is not estimated: a shift of ``u0`` is, to first order, a yaw of the camera on
the robot, which two views of the same objects cannot tell from the motion.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize_scalar

from ..errors import EstimationError

__all__ = ["SCAN_STEP_PX", "SEARCH_PX", "XTOL_PX", "HorizonEstimate", "estimate_horizon"]

#: The rows scanned each side of the given ``v0`` (px) and the scan's step (px).
SEARCH_PX, SCAN_STEP_PX = 8.0, 1.0

#: The bounded search stops at this width (px).
XTOL_PX = 0.01


@dataclass
class HorizonEstimate:
    """The horizon row estimated from two views (:func:`estimate_horizon`).

    Attributes
    ----------
    v0 : float
        The estimated row, pixels (the given one when ``success`` is false).
    std_px : float
        Its first-order standard deviation, pixels (NaN when not determined).
    v0_given : float
        The row the caller gave, pixels.
    chi2, chi2_given : float
        The best minimum's weighted residual at ``v0`` and at ``v0_given``.
    dof : int
        Degrees of freedom of ``chi2`` with the row estimated (the estimator's less one).
    success : bool
        Whether ``v0`` can be used: a minimum inside the searched rows, with a positive
        curvature of the profile.
    reason : str
        Why not ("" otherwise).
    profile : list of (float, float)
        Every ``(v0, chi2)`` evaluated, in order.
    time_s : float
        Wall time, seconds.
    """

    v0: float
    std_px: float
    v0_given: float
    chi2: float
    chi2_given: float
    dof: int
    success: bool
    reason: str = ""
    profile: list = field(default_factory=list)
    time_s: float = 0.0

    def to_dict(self) -> dict:
        """JSON-ready fields (the profile as two lists)."""
        rows, chi2 = (list(c) for c in zip(*self.profile)) if self.profile else ([], [])
        return {"v0": self.v0, "std_px": self.std_px, "v0_given": self.v0_given,
                "chi2": self.chi2, "chi2_given": self.chi2_given, "dof": self.dof,
                "success": self.success, "reason": self.reason,
                "profile_v0": rows, "profile_chi2": chi2, "time_s": self.time_s}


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
                     step_px: float = SCAN_STEP_PX, image_shapes=None) -> HorizonEstimate:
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
    HorizonEstimate
        ``success`` false, with the given row and a reason, when the profile has no
        interior minimum or is flat there (the views do not determine the row).

    Raises
    ------
    EstimationError
        for a non-positive search width or step, or a principal point that is not two
        finite numbers.
    """
    t0 = time.perf_counter()
    try:
        u0, v_given = (float(c) for c in principal_point)
    except (TypeError, ValueError):
        raise EstimationError("principal_point must be two numbers (u0, v0)") from None
    if not (math.isfinite(u0) and math.isfinite(v_given)):
        raise EstimationError(f"principal_point must be finite, got {principal_point!r}")
    if not (search_px > 0 and step_px > 0 and math.isfinite(search_px)):
        raise EstimationError("search_px and step_px must be positive and finite")
    est = _relaxed(estimator)
    profile: list[tuple[float, float]] = []
    results: dict[float, object] = {}

    def chi2_at(v: float, warm=None) -> float:
        res = est.solve(splines_a, splines_d, (u0, v), focal=focal, warm_start=warm,
                        image_shapes=image_shapes)
        c = float(res.chi2) if res.success and math.isfinite(res.chi2) else math.inf
        profile.append((float(v), c))
        results[float(v)] = res
        return c

    chi2_given = chi2_at(v_given)
    dof = int(getattr(results[v_given], "dof", 0)) - 1

    def failed(reason: str) -> HorizonEstimate:
        return HorizonEstimate(v_given, math.nan, v_given, chi2_given, chi2_given, dof,
                               False, reason, profile, time.perf_counter() - t0)

    if dof < 1:
        return failed(f"these views leave no redundant condition for the row ({dof + 1} "
                      "degree(s) of freedom of the fit, none once the row is estimated): "
                      "it needs more objects or the calibrated variant")
    n = int(math.floor(search_px / step_px))
    rows = v_given + step_px * np.arange(-n, n + 1)
    scan = [chi2_given if i == n else chi2_at(float(v)) for i, v in enumerate(rows)]
    k = int(np.argmin(scan))
    if not math.isfinite(scan[k]):
        return failed("no row of the search gave an estimate")
    if k in (0, len(rows) - 1):
        return failed(f"the residual is least at the edge of the rows searched "
                      f"(v0 = {rows[k]:.1f} px, {search_px:g} px from the given row)")
    warm = results[float(rows[k])]
    best = minimize_scalar(lambda v: chi2_at(v, warm), method="bounded",
                           bounds=(rows[k - 1], rows[k + 1]), options={"xatol": XTOL_PX})
    v_hat = float(best.x)
    c_hat = float(best.fun)
    if not math.isfinite(c_hat):
        return failed("the refined search lost the minimum")
    # the profile's curvature about v_hat, from the points evaluated within a scan step
    pts = np.array([(v, c) for v, c in profile
                    if abs(v - v_hat) <= step_px and math.isfinite(c)])
    std = math.nan
    if len(pts) >= 3:
        coef = np.polyfit(pts[:, 0] - v_hat, pts[:, 1], 2)
        if coef[0] > 0:
            var = 1.0 / coef[0]
            if dof > 0 and c_hat > dof:
                var *= c_hat / dof
            std = math.sqrt(var)
    if not math.isfinite(std):
        return failed("the residual profile is flat about its minimum: these views do "
                      "not determine the horizon row")
    return HorizonEstimate(v_hat, std, v_given, c_hat, chi2_given, dof, True, "", profile,
                           time.perf_counter() - t0)
