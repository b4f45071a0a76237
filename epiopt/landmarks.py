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
* :func:`locate_object` fits an upright ellipsoid of revolution to the silhouette's
  extreme columns and rows in several views, weighted (a column error of ``sigma_px``
  moves an edge line by ``distance sigma_px / fu``), with the covariance of its centre;
  moving along the line of sight is enough (the silhouette's height grows or shrinks).
* :func:`resect` places a view of known objects: the pose ``(x, y, alpha)`` that sees
  each object's centre on its edges' bisector and at its depth, by weighted least
  squares (two objects or more: four residuals for three unknowns), with its covariance.
  The servo loop uses it to locate the goal from the desired image and the objects
  located from its own frames, where the epipoles cannot (a goal ahead on the optical
  axis: no parallax, and an epipole near the principal point).

Numbers only (numpy, scipy).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize

from .errors import DegenerateGeometryError

__all__ = ["column_ray", "extent_depth", "locate_object", "resect", "tangent_circle",
           "triangulate"]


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
    A, b = _edge_lines(views, u0, fu)
    if len(b) < 4:
        raise DegenerateGeometryError("a tangent circle needs the edges of two views")
    if np.linalg.matrix_rank(A, tol=1e-9) < 3:
        raise DegenerateGeometryError("the silhouette edges do not determine a circle "
                                      "(parallel views)")
    sol = np.linalg.lstsq(A, b, rcond=None)[0]
    centre, radius = sol[:2], float(sol[2])
    if not radius > 0:
        raise DegenerateGeometryError(f"the silhouette edges give a radius of {radius:.3g} m")
    return centre, radius


def _edge_lines(views, u0: float, fu: float) -> tuple[np.ndarray, np.ndarray]:
    """Rows ``[n_x, n_y, -1]`` and right-hand sides ``n . p`` of the edge lines."""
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
    return np.array(rows).reshape(-1, 3), np.array(rhs)


def locate_object(views, u0: float, v0: float, fu: float, fv: float, sigma_px: float,
                  shape_frac: float = 0.05
                  ) -> tuple[np.ndarray, np.ndarray, float, float, float]:
    """An upright ellipsoid of revolution from its silhouette's extents in several views.

    Parameters
    ----------
    views : sequence of (pose, [u_left, u_right, v_top, v_bottom])
        Poses ``(x m, y m, alpha rad)`` and the silhouette's extreme columns and rows
        there, pixels.
    u0, v0, fu, fv : the camera's principal point and focal lengths, pixels.
    sigma_px : float
        Standard deviation of an extent, pixels.
    shape_frac : float
        Standard deviation of a column edge line's distance from the centre, as a fraction
        of the radius, for a footprint that is not a circle (an elongated body's edges
        shift with the direction of view).

    Returns
    -------
    centre : (2,) array, m;  cov : (2, 2) array, its covariance;  radius : float, m (the
    horizontal one);  semi_axis : float, m (the vertical one);  height : float, m (the
    centre's, above the cameras' plane).

    The unknowns ``(c_x, c_y, r, s, a)`` (``s`` minus the centre's height) fit, by
    weighted least squares, each column edge's line (:func:`tangent_circle`) and each
    row's tangent plane ``s - b z = +-sqrt(a^2 + b^2 r^2)`` at the centre's depth ``z``
    (:func:`epiopt.mpc.vertical_extent`). The rows' growth along the line of sight gives
    the depth without the column edges' parallax, which an elongated body's edges would
    bias (its height does not change with the direction of view). Raises
    :class:`DegenerateGeometryError` like :func:`tangent_circle`.
    """
    views = [(np.asarray(_pose(p), dtype=float), np.asarray(e, dtype=float)) for p, e in views]
    centre, radius = tangent_circle([(p, e[0], e[1]) for p, e in views], u0, fu)
    A, b = _edge_lines([(p, e[0], e[1]) for p, e in views], u0, fu)
    P = np.array([p for p, _ in views])
    E = np.array([e for _, e in views])
    Z = np.stack([np.cos(P[:, 2]), np.sin(P[:, 2])], axis=1)
    bt, bb = (E[:, 2] - v0) / fv, (E[:, 3] - v0) / fv
    z0 = np.einsum("ij,ij->i", centre[None, :] - P[:, :2], Z)
    if not np.all(z0 > 0) or not np.all(bb > bt):
        raise DegenerateGeometryError("the silhouette extents give no object in front of "
                                      "every view")
    # the start: each view's (s, a) for its depth (vertical_extent's closed form), averaged
    Dv = (bb - bt) * z0
    root = 0.5 * (Dv + (bt * bt - bb * bb) * radius * radius / Dv)
    a0 = float(np.sqrt(np.median(np.maximum(root * root - bt * bt * radius * radius, 1e-12))))
    s0 = float(np.median(bt * z0 + root))
    dist = np.repeat(np.hypot(*(centre[None, :] - P[:, :2]).T), 2)

    def residuals(x):
        cx, cy, r, s_, a = x
        c = np.array([cx, cy])
        z = np.einsum("ij,ij->i", c[None, :] - P[:, :2], Z)
        lines = (A[:, :2] @ c - r - b) / np.hypot(dist * sigma_px / fu, shape_frac * r)
        top = (s_ - bt * z - np.sqrt(a * a + bt * bt * r * r)) / (z * sigma_px / fv)
        bot = (s_ - bb * z + np.sqrt(a * a + bb * bb * r * r)) / (z * sigma_px / fv)
        return np.concatenate([lines, top, bot])

    sol = optimize.least_squares(residuals, [centre[0], centre[1], radius, s0, a0],
                                 method="lm", xtol=1e-12, ftol=1e-12, gtol=1e-12,
                                 max_nfev=400)
    x = sol.x
    if not (np.all(np.isfinite(x)) and x[2] > 0 and x[4] > 0):
        raise DegenerateGeometryError("the silhouette extents give no ellipsoid")
    J = sol.jac
    dof = len(sol.fun) - 5
    cov = np.linalg.pinv(J.T @ J) * (max(1.0, 2.0 * float(sol.cost) / dof) if dof > 0 else 1.0)
    return x[:2].copy(), cov[:2, :2].copy(), float(x[2]), float(abs(x[4])), -float(x[3])


def extent_depth(semi_axis: float, radius: float, v_top: float, v_bottom: float, v0: float,
                 fv: float) -> float:
    """The depth (m) of an ellipsoid of revolution ``diag(r^2, r^2, a^2)`` (vertical
    semi-axis ``semi_axis``, horizontal radius ``radius``, metres) whose silhouette spans
    the image rows ``v_top`` to ``v_bottom`` (pixels): the inverse of
    :func:`epiopt.mpc.vertical_extent` for the depth. The two tangent planes
    ``s - b z = +-sqrt(a^2 + b^2 r^2)`` (``b = (v - v0) / fv``) give
    ``z = (sqrt(a^2 + b_t^2 r^2) + sqrt(a^2 + b_b^2 r^2)) / (b_b - b_t)``."""
    bt, bb = (v_top - v0) / fv, (v_bottom - v0) / fv
    if not (bb > bt and semi_axis > 0):
        raise DegenerateGeometryError(f"no depth from the rows {v_top:.4g}, {v_bottom:.4g} px "
                                      f"and a semi-axis of {semi_axis:.3g} m")
    a2, r2 = semi_axis * semi_axis, radius * radius
    return (math.sqrt(a2 + bt * bt * r2) + math.sqrt(a2 + bb * bb * r2)) / (bb - bt)


def resect(centres, edges, depths, u0: float, fu: float, sigma_px: float,
           start=None) -> tuple[np.ndarray, np.ndarray]:
    """The pose ``(x m, y m, alpha rad)`` of a view that sees known points at known
    depths, and its covariance (3, 3).

    Parameters
    ----------
    centres : sequence of (centre (2,), cov (2, 2))
        The objects' centres (for example :func:`locate_object`'s), metres, and covariances.
    edges : sequence of (u_left, u_right)
        Each object's silhouette edges in the view, pixels: the centre of a circle is seen
        on the bisector of their rays.
    depths : sequence of (depth, std)
        Each object's centre's depth along the view's optical axis and its standard
        deviation, metres (for example from the silhouette's height, the object's height
        known from other views).
    u0, fu : principal point column and focal length, pixels.
    sigma_px : float
        Standard deviation of a column, pixels.
    start : (3,) array, optional
        A start for the solve; by default the pose where the first two objects' distances
        (their depths over the cosines of their bearings) meet, on the side where their
        bearings turn the right way.

    Two residuals per object, each over its standard deviation: the angle between the
    bisector of its edges and the direction to its centre, and the depth. The covariance
    is the Gauss-Newton one (a bisector's angle taken as uncertain as one column), scaled
    up by the chi-square per degree of freedom when that exceeds one.

    Raises
    ------
    DegenerateGeometryError
        with fewer than two objects, or when no pose in front of the objects fits.
    """
    cs = np.array([np.asarray(c, dtype=float) for c, _ in centres]).reshape(-1, 2)
    Cs = [np.asarray(C, dtype=float).reshape(2, 2) for _, C in centres]
    edges = np.asarray(edges, dtype=float).reshape(-1, 2)
    mid = np.arctan((edges - u0) / fu).mean(axis=1)
    dist = np.array([[float(d), float(e)] for d, e in depths]).reshape(-1, 2)
    if len(cs) < 2 or len(mid) != len(cs) or len(dist) != len(cs):
        raise DegenerateGeometryError("placing a view needs two objects or more")
    if not (np.all(dist > 0) and np.all(np.isfinite(dist))):
        raise DegenerateGeometryError("an object's depth is not a positive number")

    def sigmas(g):
        v = cs - g[None, :2]
        D = np.hypot(v[:, 0], v[:, 1])
        u = v / D[:, None]
        t = np.stack([-u[:, 1], u[:, 0]], axis=1)
        z = np.array([math.cos(g[2]), math.sin(g[2])])
        s_t = np.array([float(ti @ C @ ti) for ti, C in zip(t, Cs, strict=True)])
        s_r = np.array([float(z @ C @ z) for C in Cs])
        s_b = np.sqrt((sigma_px / fu) ** 2 + s_t / D ** 2)
        s_d = np.sqrt(dist[:, 1] ** 2 + s_r)
        return s_b, s_d

    def raw(g):
        v = cs - g[None, :2]
        ang = np.arctan2(v[:, 1], v[:, 0])
        rb = np.remainder(ang - (g[2] - mid) + math.pi, 2 * math.pi) - math.pi
        rd = v @ np.array([math.cos(g[2]), math.sin(g[2])]) - dist[:, 0]
        return rb, rd

    g = np.asarray(start if start is not None
                   else _resection_start(cs, dist[:, 0] / np.cos(mid), mid), dtype=float).copy()
    def whitened(x, s_b, s_d):
        rb, rd = raw(x)
        return np.concatenate([rb / s_b, rd / s_d])

    for _ in range(2):  # the standard deviations at the solution
        sol = optimize.least_squares(whitened, g, args=sigmas(g), method="lm", xtol=1e-12,
                                     ftol=1e-12, gtol=1e-12, max_nfev=200)
        g = sol.x
    ahead = (cs - g[None, :2]) @ np.array([math.cos(g[2]), math.sin(g[2])])
    if not (np.all(np.isfinite(g)) and np.all(ahead > 0)):
        raise DegenerateGeometryError("no pose in front of the objects fits them")
    J = sol.jac
    cov = np.linalg.pinv(J.T @ J)
    dof = 2 * len(cs) - 3
    cov = cov * max(1.0, 2.0 * float(sol.cost) / dof)
    g[2] = math.remainder(g[2], 2.0 * math.pi)
    return g, cov


def _resection_start(cs: np.ndarray, dist: np.ndarray, mid: np.ndarray) -> np.ndarray:
    """A pose from the first two objects: where their distances meet, on the side where
    the bearings (ray angles ``alpha - mid``) turn the right way."""
    (c1, c2), (d1, d2) = cs[:2], dist[:2]
    base = c2 - c1
    L = float(np.hypot(*base))
    if L <= 0:
        raise DegenerateGeometryError("two objects at the same place")
    e = base / L
    a = (d1 * d1 - d2 * d2 + L * L) / (2 * L)
    h = math.sqrt(max(0.0, d1 * d1 - a * a))
    best = None
    for sgn in (1.0, -1.0):
        p = c1 + a * e + sgn * h * np.array([-e[1], e[0]])
        b1 = math.atan2(*(c1 - p)[::-1])
        b2 = math.atan2(*(c2 - p)[::-1])
        err = abs(math.remainder((b1 - b2) - (mid[1] - mid[0]), 2 * math.pi))
        alpha = math.remainder(b1 + mid[0], 2 * math.pi)
        if best is None or err < best[0]:
            best = (err, np.array([p[0], p[1], alpha]))
    return best[1]
