"""Input checks and identifiability of the epipole estimators.

Counting equations (:doc:`/geometry`, "Counting equations")
-----------------------------------------------------------
Each object seen in both views gives two epipolar tangent pairs, hence two label
equations ``eta_d = kappa eta_a`` (one per outer tangent). The unknowns are

==============  ==================================  =========  ====================
variant         unknowns                            count      objects needed
==============  ==================================  =========  ====================
``general``     ``rho_a, rho_d, kappa``             3          2 (more help)
``calibrated``  ``rho_a, rho_d`` (``kappa`` from    2          1 (then several exact
                the focal length)                              roots: ambiguous)
``symmetric``   ``rho`` (``rho_d = -rho_a``,        1          1
                ``kappa = 1``, Eq. (9))
==============  ==================================  =========  ====================

An object whose apparent contour is symmetric about the horizon ``v = v0`` in both
views (a sphere centred at the camera's height) has tangent labels ``(-c, c)`` from
every point of the horizon: its two equations collapse into one (the label ratio is
``-1`` whatever the epipoles, so Eq. (10) says nothing; only the magnitude ``c`` is
left). Such an object therefore counts as one equation, every other object as two,
and a request with fewer equations than unknowns is refused with an
:class:`~epiopt.errors.EstimationError` naming the objects. With as many equations
as unknowns (one object, calibrated) the problem is square: its several exact roots
are reported as ambiguity, not hidden.

Spheres, and objects close to them, give less (found and checked in
``tests/test_estimation.py``): the two tangent planes to a sphere through a
horizontal line at the camera's height depend only on the line's horizontal distance
to the centre, so in every variant a sphere contributes *one* condition on the
epipoles (the distances from the hypothesised baselines of the two views to its
centre are equal), and the label scale it implies is the one the focal length
predicts. Hence one sphere with a known focal length leaves a one-parameter family of
exact solutions, and two spheres (calibrated or not) a finite set of exact solutions
of which the true one is only one. A non-spherical object (a yawed ellipsoid) gives
two conditions, so one sphere and one ellipsoid, or two ellipsoids, determine the
epipoles; the paper's football is close enough to a sphere that with the paper's
scene a second, almost exact, minimum is common. This is not detected from the
contours (it is a property of the 3-D shapes); the estimators report it as
ambiguity (several distinct minima with near-zero objectives).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from ..contours import ClosedBSpline, fit_closed_bspline
from ..errors import ContourError, EstimationError

__all__ = [
    "MIN_OBJECTS",
    "UNKNOWNS",
    "check_focal",
    "check_identifiable",
    "check_image_shapes",
    "check_n_objects",
    "check_principal_point",
    "count_equations",
    "horizon_asymmetry",
    "prepare_splines",
    "variant_name",
]

#: Number of scalar unknowns of each variant (besides the tangency parameters).
UNKNOWNS = {"general": 3, "calibrated": 2, "symmetric": 1}

#: Smallest number of objects for which a variant can be determined (asymmetric objects).
MIN_OBJECTS = {"general": 2, "calibrated": 1, "symmetric": 1}


def variant_name(calibrated: bool, symmetric: bool) -> str:
    """``"symmetric"`` (Eq. (9) form; the focal length is not needed), else
    ``"calibrated"`` or ``"general"``."""
    if symmetric:
        return "symmetric"
    return "calibrated" if calibrated else "general"


def check_n_objects(n_objects: Any, variant: str) -> int:
    """Validate the number of objects of an estimator for a variant.

    Raises
    ------
    EstimationError
        for a non-integer or too small number (an under-determined request).
    """
    if isinstance(n_objects, bool) or not isinstance(n_objects, (int, np.integer)):
        raise EstimationError(f"n_objects must be a positive integer, got {n_objects!r}")
    n = int(n_objects)
    if n < 1:
        raise EstimationError(f"n_objects must be a positive integer, got {n}")
    need = MIN_OBJECTS[variant]
    if n < need:
        raise EstimationError(
            f"the {variant} case is under-determined with {n} object(s): {n} object(s) give "
            f"{2 * n} tangent pairs (label equations) for {UNKNOWNS[variant]} unknowns "
            f"(rho_a, rho_d and the label scale kappa); use at least {need} objects, or the "
            "calibrated variant (known focal length) or the symmetric one (Eq. (9))"
        )
    return n


def check_principal_point(principal_point: Any) -> tuple[float, float]:
    """``(u0, v0)`` as two finite floats (pixels), or :class:`EstimationError`."""
    try:
        pp = np.asarray(principal_point, dtype=float).ravel()
    except (TypeError, ValueError) as exc:
        raise EstimationError(
            f"principal_point must be two numbers (u0, v0), got {principal_point!r}"
        ) from exc
    if pp.shape != (2,) or not np.all(np.isfinite(pp)):
        raise EstimationError(
            f"principal_point must be two finite numbers (u0, v0) in pixels, got "
            f"{principal_point!r}"
        )
    return float(pp[0]), float(pp[1])


def check_focal(focal: Any, required: bool) -> float | None:
    """A positive finite focal length ``fu`` (pixels), or None when not required."""
    if focal is None:
        if required:
            raise EstimationError(
                "the calibrated variant needs the focal length: pass focal=fu (pixels)"
            )
        return None
    try:
        f = float(focal)
    except (TypeError, ValueError) as exc:
        raise EstimationError(f"focal must be a number (pixels), got {focal!r}") from exc
    if not math.isfinite(f) or f <= 0.0:
        raise EstimationError(f"focal must be a positive finite number of pixels, got {f}")
    return f


def check_image_shapes(image_shapes: Any) -> None:
    """Refuse two views taken with images of different sizes.

    ``image_shapes`` is None or a pair of shapes (``image.shape`` of each view); the
    estimators assume one camera (one principal point) for both views.
    """
    if image_shapes is None:
        return
    try:
        sa, sd = image_shapes
        sa, sd = tuple(int(v) for v in sa[:2]), tuple(int(v) for v in sd[:2])
    except (TypeError, ValueError) as exc:
        raise EstimationError(
            f"image_shapes must be a pair of image shapes, got {image_shapes!r}"
        ) from exc
    if sa != sd:
        raise EstimationError(
            f"the two views have images of different sizes ({sa[1]}x{sa[0]} and "
            f"{sd[1]}x{sd[0]} pixels): the estimators assume one camera with one "
            "principal point; resample the images or use the same camera"
        )


def _as_spline(obj: Any, view: str, k: int, fit: bool) -> ClosedBSpline:
    where = f"contour {k} of view {view}"
    if isinstance(obj, ClosedBSpline):
        if not np.all(np.isfinite(obj.ctrl)):  # pragma: no cover - ClosedBSpline refuses
            raise EstimationError(f"{where} has non-finite control points")
        return obj
    if not fit:
        raise EstimationError(f"{where} must be a ClosedBSpline, got {type(obj).__name__}")
    try:
        pts = np.asarray(obj, dtype=float)
    except (TypeError, ValueError) as exc:
        raise EstimationError(f"{where} must be a ClosedBSpline or an (M, 2) array of "
                              f"points, got {type(obj).__name__}") from exc
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] == 0:
        raise EstimationError(f"{where} is empty or not an (M, 2) array (shape {pts.shape})")
    if not np.all(np.isfinite(pts)):
        raise EstimationError(f"{where} contains NaN or infinite points")
    try:
        return fit_closed_bspline(pts)
    except ContourError as exc:
        raise EstimationError(f"{where} cannot be fitted by a closed B-spline: {exc}") from exc


def prepare_splines(splines_a: Any, splines_d: Any, n_objects: int | None = None,
                    fit: bool = True) -> tuple[list[ClosedBSpline], list[ClosedBSpline]]:
    """Check the two lists of corresponding contours (one per object, same order).

    Entries may be :class:`~epiopt.contours.ClosedBSpline` or ordered ``(M, 2)``
    point arrays (pixels), which are fitted with
    :func:`~epiopt.contours.fit_closed_bspline` when ``fit`` is true.

    Raises
    ------
    EstimationError
        for lists of different lengths, a length different from ``n_objects``, empty
        lists, or an empty/NaN contour.
    """
    out = []
    for view, lst in (("a", splines_a), ("d", splines_d)):
        if isinstance(lst, (ClosedBSpline, np.ndarray)) or not isinstance(lst, Sequence):
            raise EstimationError(
                f"the contours of view {view} must be a list (one entry per object), got "
                f"{type(lst).__name__}"
            )
        if len(lst) == 0:
            raise EstimationError(f"view {view} has no contours")
        out.append([_as_spline(obj, view, k, fit) for k, obj in enumerate(lst)])
    sa, sd = out
    if len(sa) != len(sd):
        raise EstimationError(
            f"the views have different numbers of contours ({len(sa)} and {len(sd)}): the "
            "contours must correspond one to one (match them first)"
        )
    if n_objects is not None and len(sa) != n_objects:
        raise EstimationError(
            f"this estimator was built for {n_objects} object(s), got {len(sa)} contour pairs"
        )
    return sa, sd


def horizon_asymmetry(points: np.ndarray, v0: float, quick_accept: float = 0.05) -> float:
    """How far a closed contour is from being symmetric about the horizon ``v = v0``.

    The largest distance from the mirror image ``(u, 2 v0 - v)`` of a contour point to
    the contour, divided by the contour's size (bounding-box diagonal); 0 for a
    contour symmetric about the horizon. ``points`` are dense samples, pixels.
    """
    p = np.asarray(points, dtype=float)
    lo, hi = p.min(axis=0), p.max(axis=0)
    size = float(np.hypot(*(hi - lo)))
    if size <= 0.0:
        return 0.0
    # A lower bound first (cheap): the mirror image of the highest point must reach the
    # lowest one. Most contours (objects off the horizon) are decided here.
    bound = abs((hi[1] - v0) + (lo[1] - v0)) / size
    if bound > quick_accept:
        return float(bound)
    mirrored = np.column_stack([p[:, 0], 2.0 * v0 - p[:, 1]])
    # Distance to the polygon: nearest vertex, refined by the two adjacent edges.
    idx = cKDTree(p).query(mirrored)[1]
    best = np.full(len(p), np.inf)
    n = len(p)
    for j in (-1, 0):
        a = p[(idx + j) % n]
        b = p[(idx + j + 1) % n]
        ab = b - a
        t = np.clip(np.sum((mirrored - a) * ab, axis=1) / np.maximum(
            np.sum(ab * ab, axis=1), 1e-300), 0.0, 1.0)
        d = np.hypot(*(mirrored - a - t[:, None] * ab).T)
        best = np.minimum(best, d)
    return float(best.max() / size)


def count_equations(samples_a: list[np.ndarray], samples_d: list[np.ndarray], v0: float,
                    tol: float) -> tuple[int, list[int]]:
    """Number of independent label equations and the horizon-symmetric objects.

    Returns
    -------
    n_equations : int
        Two per object, one per object symmetric about the horizon in both views.
    symmetric_objects : list of int
        Indices of those objects.
    """
    n_eq, sym = 0, []
    for k, (pa, pd) in enumerate(zip(samples_a, samples_d, strict=True)):
        if horizon_asymmetry(pa, v0) < tol and horizon_asymmetry(pd, v0) < tol:
            sym.append(k)
            n_eq += 1
        else:
            n_eq += 2
    return n_eq, sym


def check_identifiable(samples_a: list[np.ndarray], samples_d: list[np.ndarray], v0: float,
                       variant: str, tol: float) -> tuple[int, list[int]]:
    """Refuse an under-determined request (see the module docstring).

    Raises
    ------
    EstimationError
        when the objects give fewer independent equations than the variant has
        unknowns.
    """
    n_eq, sym = count_equations(samples_a, samples_d, v0, tol)
    need = UNKNOWNS[variant]
    if n_eq < need:
        what = ""
        if sym:
            what = (f"; object(s) {sym} have contours symmetric about the horizon v = v0 "
                    f"(relative asymmetry below {tol:g}) in both views, so their two "
                    "tangents give one equation (their label ratio is -1 from every "
                    "horizon point): place objects above or below the camera's height")
        raise EstimationError(
            f"the {variant} case is under-determined: {len(samples_a)} object(s) give "
            f"{n_eq} independent label equation(s) for {need} unknowns{what}"
        )
    return n_eq, sym
