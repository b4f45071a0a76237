r"""Objects located from two images and a relative pose: rays, triangulation, tangent circles.

The servo loop knows the relative pose of the two cameras once it tracks the goal
(:mod:`epiopt.tracking`); with it, what each image shows of an object can be placed in the
motion plane. An image column ``u`` (pixels) seen from a pose ``(x, y, alpha)`` is the
ray from the camera centre along

.. math:: d = z_c + \frac{u - u_0}{f_u} x_c, \qquad z_c = (\cos\alpha, \sin\alpha), \quad
          x_c = (\sin\alpha, -\cos\alpha),

the optical axis and the image-right axis of :mod:`epiopt.geometry`.

* :func:`triangulate` intersects the rays of one column in each of two views (for
  example an object's centroid): the point, and its depth along each optical axis.
* :func:`tangent_circle` fits the circle tangent to the rays of an object's silhouette
  edges (its leftmost and rightmost columns) in two or more views: each edge ray is a
  line the object touches from a known side, so centre and radius solve a linear least
  squares problem, ``n_k . c - r = n_k . p_k`` (``n_k`` the line's normal towards the
  object, ``p_k`` the camera centre).

Numbers only (numpy).
"""

from __future__ import annotations

import math

import numpy as np

from .errors import DegenerateGeometryError

__all__ = ["column_ray", "tangent_circle", "triangulate"]


def _pose(pose) -> tuple[float, float, float]:
    if hasattr(pose, "alpha"):
        return float(pose.x), float(pose.y), float(pose.alpha)
    x, y, alpha = pose[:3]
    return float(x), float(y), float(alpha)


def _axes(alpha: float) -> tuple[np.ndarray, np.ndarray]:
    return (np.array([math.cos(alpha), math.sin(alpha)]),
            np.array([math.sin(alpha), -math.cos(alpha)]))


def column_ray(pose, u: float, u0: float, fu: float) -> tuple[np.ndarray, np.ndarray]:
    """The ray of image column ``u`` (pixels) from ``pose``: ``(origin, unit direction)``.

    ``pose``: ``(x m, y m, alpha rad)`` (a :class:`~epiopt.geometry.PlanarPose` or a
    sequence); ``u0``, ``fu``: principal point column and focal length, pixels.
    """
    x, y, alpha = _pose(pose)
    zc, xc = _axes(alpha)
    d = zc + (float(u) - u0) / fu * xc
    return np.array([x, y]), d / np.linalg.norm(d)


def triangulate(pose_1, u_1: float, pose_2, u_2: float, u0: float, fu: float,
                min_angle_deg: float = 0.5) -> tuple[np.ndarray, float, float]:
    """The point seen at column ``u_1`` from ``pose_1`` and ``u_2`` from ``pose_2``.

    Returns
    -------
    point : (2,) array, metres (world frame)
    depth_1, depth_2 : float
        Its depth along each camera's optical axis, metres (negative: behind).

    Raises
    ------
    DegenerateGeometryError
        when the two rays are within ``min_angle_deg`` of parallel (no parallax).
    """
    o1, d1 = column_ray(pose_1, u_1, u0, fu)
    o2, d2 = column_ray(pose_2, u_2, u0, fu)
    cross = d1[0] * d2[1] - d1[1] * d2[0]
    if abs(cross) < math.sin(math.radians(min_angle_deg)):
        raise DegenerateGeometryError(
            f"the rays are {math.degrees(math.asin(min(1.0, abs(cross)))):.3g} deg from "
            f"parallel (< {min_angle_deg:g} deg): no parallax to triangulate")
    t = np.linalg.solve(np.column_stack([d1, -d2]), o2 - o1)
    point = 0.5 * ((o1 + t[0] * d1) + (o2 + t[1] * d2))
    depth = [float((point - o) @ _axes(_pose(p)[2])[0])
             for o, p in ((o1, pose_1), (o2, pose_2))]
    return point, depth[0], depth[1]


def tangent_circle(views, u0: float, fu: float) -> tuple[np.ndarray, float]:
    """The circle tangent to an object's silhouette-edge rays seen from two or more views.

    Parameters
    ----------
    views : sequence of (pose, u_left, u_right)
        A pose ``(x, y, alpha)`` and the object's leftmost and rightmost image columns
        there (pixels).
    u0, fu : principal point column and focal length, pixels.

    Returns
    -------
    centre : (2,) array, metres;  radius : float, metres

    Raises
    ------
    DegenerateGeometryError
        with fewer than two views, or when the rays do not determine a circle in front
        of the cameras (parallel views, a negative radius).
    """
    rows, rhs = [], []
    for pose, u_left, u_right in views:
        if not u_left < u_right:
            raise DegenerateGeometryError(f"a silhouette's left edge ({u_left:g} px) is not "
                                          f"left of its right edge ({u_right:g} px)")
        for u, side in ((u_left, -1.0), (u_right, 1.0)):
            o, d = column_ray(pose, u, u0, fu)
            # the line's normal towards the object: (d_y, -d_x) points to the right of the
            # ray; the object lies right of the left edge and left of the right edge
            n = -side * np.array([d[1], -d[0]])
            rows.append([n[0], n[1], -1.0])
            rhs.append(float(n @ o))
    if len(rows) < 4:
        raise DegenerateGeometryError("a tangent circle needs the edges of two views")
    A, b = np.array(rows), np.array(rhs)
    if np.linalg.matrix_rank(A, tol=1e-9) < 3:
        raise DegenerateGeometryError("the silhouette edges do not determine a circle "
                                      "(parallel views)")
    sol = np.linalg.lstsq(A, b, rcond=None)[0]
    centre, radius = sol[:2], float(sol[2])
    if not radius > 0:
        raise DegenerateGeometryError(f"the silhouette edges give a radius of {radius:.3g} m")
    return centre, radius
