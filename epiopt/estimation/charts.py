r"""Charts of the epipole on the horizon: angles, inverse displacements, scaled points.

Points are centred on the principal point and divided by a pixel scale ``L``:
``(u, v) = ((u_px - u0) / L, (v_px - v0) / L)`` (:func:`scaled_points`). An epipole on
the horizon is the homogeneous point ``e = (cos t, 0, sin t)`` (:doc:`/geometry`,
"Epipoles on the horizon": ``(1, 0, r)`` scaled by ``cos t``): ``r = L rho = tan t``
(:func:`t_from_rho`, :func:`rho_from_t`), so ``t = 0`` is the epipole at infinity (the
goal of the servoing) and ``t = +-pi/2`` the epipole at the principal point (aligned
cameras); ``t`` and ``t + pi`` are the same point. The canonical chart is ``t`` in
``[-pi/2, pi/2]`` (``cos t >= 0``, :func:`canonical_t`); the direction used to tell
solutions apart is ``psi = pi/2 - t`` in ``[0, pi]``, in degrees
:func:`epiopt.geometry.epipole_direction_deg` (with ``L = fu`` the angle between the
baseline and the optical axis), compared modulo 180 degrees
(:func:`angle_distance_deg`).

The scale ``L`` of a solve is :func:`pixel_scale`. Everything here is vectorised numpy.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "HALF_PI",
    "angle_distance_deg",
    "angle_grid",
    "canonical_t",
    "pixel_scale",
    "rho_from_t",
    "scaled_points",
    "stretch_t",
    "t_from_rho",
]

HALF_PI = 0.5 * math.pi


def t_from_rho(rho, scale: float) -> np.ndarray:
    """Epipole angle ``t = atan(L rho)`` in the canonical chart, radians."""
    return np.arctan(np.asarray(rho, dtype=float) * scale)


def rho_from_t(t, scale: float) -> np.ndarray:
    """Inverse displacement ``rho = tan(t) / L`` (1/pixel); 0 exactly at ``t = 0``.

    A 0-d array for a number (the estimator's per-solve scalars: numpy's sine and cosine,
    the numbers of the array path, without its error-state context), an array of the
    shape of ``t`` otherwise.
    """
    if isinstance(t, (float, int)) and not isinstance(t, bool):
        t = float(t)
        if t == 0.0:
            return np.array(0.0)
        c = np.cos(t)
        return np.array((np.sin(t) / c if abs(c) > 1e-300 else math.inf) / scale)
    t = np.asarray(t, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.cos(t)
        rho = np.where(np.abs(c) > 1e-300, np.sin(t) / np.where(np.abs(c) > 1e-300, c, 1.0),
                       np.inf) / scale
    return np.where(t == 0.0, 0.0, rho)


def canonical_t(t) -> np.ndarray:
    """``t`` moved by a multiple of pi into ``[-pi/2, pi/2)``."""
    return np.mod(np.asarray(t, dtype=float) + HALF_PI, math.pi) - HALF_PI


def angle_grid(n: int) -> np.ndarray:
    """``n`` epipole angles ``-pi/2 + k pi / n`` (a periodic grid: the principal point,
    ``-pi/2``, and, for even ``n``, the epipole at infinity, 0, are on it)."""
    return -HALF_PI + np.arange(n) * (math.pi / n)


def stretch_t(t_g, sigma: float) -> np.ndarray:
    """Angle in the chart of scale ``L`` of the angle ``t_g`` of scale ``L_g``.

    ``tan t = sigma tan t_g`` with ``sigma = L / L_g``; keeps ``cos t >= 0``.
    """
    t_g = np.asarray(t_g, dtype=float)
    return np.arctan2(sigma * np.sin(t_g), np.cos(t_g))


def angle_distance_deg(psi1, psi2) -> np.ndarray:
    """Distance between line directions (degrees, modulo 180)."""
    d = np.abs(np.asarray(psi1, dtype=float) - np.asarray(psi2, dtype=float)) % 180.0
    return np.minimum(d, 180.0 - d)


def scaled_points(points: np.ndarray, principal_point, scale: float) -> np.ndarray:
    """Pixel points ``(M, 2)`` to centred, scaled coordinates ``(p - pp) / L``."""
    return (np.asarray(points, dtype=float) - np.asarray(principal_point, dtype=float)) / scale



def pixel_scale(principal_point, points, *, focal: float | None = None,
                scale: float | None = None) -> float:
    """The pixel scale ``L`` of the scaled coordinates and unknowns ``r = L rho``.

    ``scale`` when given; else the focal length ``fu`` (then ``psi`` is the angle
    between the baseline and the optical axis); else ``2 max(|u0|, |v0|)`` (the image
    size for a central principal point), at least the contours' largest distance from
    the principal point along either axis, and at least 1.

    Parameters
    ----------
    principal_point : (u0, v0)
        Pixels.
    points : list of (M, 2) arrays
        Contour samples of both views, pixels.
    focal : float, optional
        ``fu``, pixels.
    scale : float, optional
        An explicit scale, pixels.

    Returns
    -------
    float
        ``L``, pixels.
    """
    if scale is not None:
        return float(scale)
    if focal is not None:
        return focal
    pp = principal_point
    ext = max(float(np.max(np.abs(p - np.asarray(pp)))) for p in points)
    return max(2.0 * max(abs(pp[0]), abs(pp[1])), ext, 1.0)
