r"""One home for the lines and outlines the figures draw (pixels; world metres from above).

Image coordinates are OpenCV's ``(u, v)``: u right, v down, pixel centres at integers,
the image covering ``[-0.5, width - 0.5] x [-0.5, height - 0.5]``. A line is the
homogeneous triple ``(a, b, c)`` with ``a u + b v + c = 0``.

:func:`epipolar_line`
    The line through the horizon epipole ``e = (1, 0, rho)`` (centred homogeneous
    coordinates, ``rho = 1 / de`` in 1/pixel) and a point: ``l = e x x =
    (-rho v, rho u - 1, v)`` in centred coordinates, finite at ``rho = 0`` (a horizontal
    line: the epipole at infinity) and for vertical lines. Through a tangency point of a
    contour it is that contour's epipolar tangent.
:func:`clip_line`
    The segment of a line inside a box (the image), or None.
:func:`tangent_segment`, :func:`tangent_segments`
    Both at once: the drawn segment of the epipolar tangent through a contour point;
    the tangents of a B-spline contour at given parameters.
:func:`image_box`
    The box of a ``width x height`` image.
:func:`draw_footprint`
    An object's outline seen from above (:meth:`epiopt.scene.Sphere.footprint`) filled in
    a matplotlib Axes.

Only :func:`draw_footprint` touches matplotlib (an Axes it is given); the rest is numbers.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["clip_line", "draw_footprint", "epipolar_line", "image_box", "tangent_segment",
           "tangent_segments"]


def epipolar_line(rho: float, point, principal_point, *, centred: bool = False,
                  normalise: bool = True) -> np.ndarray:
    """The line through the horizon epipole ``e = (1, 0, rho)`` and a point, in pixels.

    Parameters
    ----------
    rho : float
        Inverse displacement ``1 / de`` of the epipole on the horizon, 1/pixel.
    point : (float, float)
        A point of the line: pixels, or centred pixels ``(u - u0, v - v0)`` with
        ``centred=True`` (the point ``(0, eta)`` gives the line of label ``eta``,
        :func:`epiopt.tangents.tangent_labels`).
    principal_point : (float, float)
        ``(u0, v0)``, pixels.
    centred : bool
        ``point`` is in centred coordinates.
    normalise : bool
        Scale the line to ``a^2 + b^2 = 1`` (then ``a u + b v + c`` is the signed
        distance in pixels); NaN for the degenerate line ``a = b = 0``.

    Returns
    -------
    ndarray, shape (3,)
        ``(a, b, c)`` in pixel coordinates: ``a u + b v + c = 0``.
    """
    pp = principal_point
    u, v = (point[0], point[1]) if centred else (point[0] - pp[0], point[1] - pp[1])
    a, b, c = -rho * v, rho * u - 1.0, v  # e x (u, v, 1), centred
    line = np.array([a, b, c - a * pp[0] - b * pp[1]])
    if not normalise:
        return line
    n = math.hypot(line[0], line[1])
    return line / n if n > 0 else np.full(3, np.nan)


def image_box(width: float, height: float) -> tuple[float, float, float, float]:
    """``(u_min, u_max, v_min, v_max)`` of a ``width x height`` image (pixel edges)."""
    return (-0.5, width - 0.5, -0.5, height - 0.5)


def clip_line(line, box) -> np.ndarray | None:
    """The segment of a line inside a box, or None when the line misses it.

    Parameters
    ----------
    line : (3,) array_like
        ``(a, b, c)`` with ``a u + b v + c = 0`` (pixels).
    box : (u_min, u_max, v_min, v_max)

    Returns
    -------
    ndarray, shape (2, 2) or None
        The two end points ``(u, v)``.
    """
    a, b, c = (float(x) for x in line)
    u0, u1, v0, v1 = box
    if not all(math.isfinite(x) for x in (a, b, c)) or (a == 0 and b == 0):
        return None
    pts = []
    if b != 0:
        for u in (u0, u1):
            v = -(a * u + c) / b
            if v0 - 1e-9 <= v <= v1 + 1e-9:
                pts.append((u, v))
    if a != 0:
        for v in (v0, v1):
            u = -(b * v + c) / a
            if u0 - 1e-9 <= u <= u1 + 1e-9:
                pts.append((u, v))
    if len(pts) < 2:
        return None
    pts = np.array(pts)
    # the two points farthest apart (corners can be found twice)
    d = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=-1)
    i, j = np.unravel_index(int(np.argmax(d)), d.shape)
    if d[i, j] == 0:
        return None
    return pts[[i, j]]


def tangent_segment(rho: float, point, principal_point, box) -> np.ndarray | None:
    """The part inside ``box`` of the epipolar line through a contour point (pixels).

    Through a tangency point of a contour (:func:`epiopt.tangents.tangent_parameters`,
    :func:`epiopt.tangents.conic_tangents`) this is the drawn epipolar tangent.

    Returns
    -------
    ndarray, shape (2, 2) or None
        End points ``(u, v)``, or None when the line misses the box.
    """
    return clip_line(epipolar_line(rho, point, principal_point), box)


def tangent_segments(spline, params, rho: float, principal_point, box) -> list[list[float]]:
    """The epipolar tangents of one contour at parameters ``params``, clipped to ``box``.

    Each line passes through the tangency point ``x(s)`` of the B-spline ``spline`` and
    the horizon epipole ``e = (1, 0, rho)`` (:func:`tangent_segment`).

    Returns
    -------
    list of [u0, v0, u1, v1, x_u, x_v]
        Per parameter ``s``: the end points inside the box (NaN when the line misses it)
        and the tangency point, pixels.
    """
    out = []
    for s in np.asarray(params, dtype=float):
        x = spline.evaluate(float(s))
        seg = tangent_segment(rho, x, principal_point, box)
        ends = [math.nan] * 4 if seg is None else seg.ravel().tolist()
        out.append([*ends, float(x[0]), float(x[1])])
    return out


def draw_footprint(ax, outline, name: str | None = None, *, color="0.8", ec="0.4",
                   lw: float = 0.8, fontsize: float = 7):
    """Fill an object's outline seen from above (``(n, 2)`` world metres) in ``ax``.

    ``outline`` is :meth:`~epiopt.scene.Sphere.footprint` (or its JSON copy); ``name``,
    when given, is written at its centroid.
    """
    xy = np.asarray(outline, dtype=float)
    patches = ax.fill(xy[:, 0], xy[:, 1], color=color, ec=ec, lw=lw)
    if name:
        ax.annotate(name, xy.mean(axis=0), ha="center", va="center", fontsize=fontsize)
    return patches
