r"""Scenes of smooth objects and their exact apparent contours.

A :class:`Scene` is a :class:`~epiopt.geometry.Camera` and a few smooth objects
(:class:`Sphere`, :class:`Ellipsoid`) placed in the world frame of
:mod:`epiopt.geometry` (metres, Z up, every camera centre in the plane Z = 0, so
objects on a floor below the camera have negative Z).

Exact apparent contours
-----------------------
An ellipsoid is the image of the unit sphere under the affine map
``X = c + R S y`` (``R`` the yaw about Z, ``S = diag(semi_axes)``). With
``H = [[R S, c], [0, 1]]`` its point quadric is ``Q = H^-T diag(1, 1, 1, -1) H^-1``
(``X^T Q X = 0`` on the surface, negative inside) and its dual quadric is
``Q* = H diag(1, 1, 1, -1) H^T``. With the camera matrix ``P`` of
:func:`~epiopt.geometry.projection_matrix`, the dual image conic is
``C* = P Q* P^T`` and the apparent contour is the conic ``C = inv(C*)``
(Hartley & Zisserman, result 8.9; :doc:`/geometry`, "Exact apparent contours").
:class:`Conic` holds it in pixels and samples it, measures exact Euclidean distances
to it and gives its bounding box from the dual conic.

Scene files
-----------
Scenes are TOML files that can be written by hand (:func:`load_scene`)::

    name = "two objects"                  # optional
    [camera]                              # all six keys required
    fu = 400.0
    fv = 400.0
    u0 = 160.0
    v0 = 120.0
    width = 320
    height = 240
    [render]                              # optional
    background = 0.2                      # grey level of the background, [0, 1]
    [[objects]]
    kind = "sphere"
    center = [0.0, 0.25, -0.35]           # metres, world frame
    radius = 0.12                         # metres, > 0
    name = "ball"                         # optional
    albedo = 0.8                          # optional grey level, [0, 1]
    [[objects]]
    kind = "ellipsoid"
    center = [-0.1, -0.25, -0.30]
    semi_axes = [0.09, 0.09, 0.16]        # along the object's x, y, z axes, metres
    yaw_deg = 30.0                        # optional rotation about Z, degrees

Unknown or mistyped keys, missing keys, wrong types and non-positive sizes raise
:class:`~epiopt.errors.SceneError` naming the file, the table and the key. The
package ships ``default.toml`` (the paper's two-object experiment, the package
default, :func:`default_scene`) and ``circular.toml`` (the football alone, the
paper's circular experiment of Fig. 16) in ``epiopt/data/scenes``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import tables
from .errors import SceneError
from .geometry import Camera, PlanarPose, check_principal_point, projection_matrix

__all__ = [
    "Conic",
    "Ellipsoid",
    "ObjectView",
    "Scene",
    "Sphere",
    "Visibility",
    "camera_from_table",
    "default_scene",
    "load_scene",
    "paper_poses",
    "scene_from_dict",
    "shipped_scenes",
]

#: Default grey level of an object (rendering), in [0, 1].
DEFAULT_ALBEDO = 0.8
#: Default grey level of the background (rendering), in [0, 1].
DEFAULT_BACKGROUND = 0.2


# --------------------------------------------------------------------------- checks
def _real(name: str, value: Any) -> float:
    return tables.check_value(name, value, tables.real(), SceneError)


def _vector3(name: str, value: Any) -> np.ndarray:
    return tables.check_value(name, value, tables.vector3(), SceneError)


def _grey(name: str, value: Any) -> float:
    return tables.check_value(name, value, tables.grey(), SceneError)


def _yaw_rotation(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# --------------------------------------------------------------------------- objects
class _QuadricObject:
    """Shared geometry of an ellipsoid given by centre, rotation and semi-axes."""

    center: np.ndarray
    kind: str
    name: str
    albedo: float

    @property
    def semi_axes_array(self) -> np.ndarray:  # overridden
        raise NotImplementedError

    @property
    def rotation(self) -> np.ndarray:
        """World-from-object rotation (3x3); columns are the object's axes."""
        return np.eye(3)

    def affine(self) -> np.ndarray:
        """``H`` (4x4): maps unit-sphere coordinates ``y`` to world points ``c + R S y``."""
        H = np.eye(4)
        H[:3, :3] = self.rotation * self.semi_axes_array[None, :]
        H[:3, 3] = self.center
        return H

    def quadric(self) -> np.ndarray:
        """Point quadric ``Q`` (4x4, world metres): ``X^T Q X = 0`` on the surface.

        Normalised so that ``X^T Q X = |S^-1 R^T (x - c)|^2 - 1`` for ``X = (x, 1)``:
        negative inside, zero on the surface.
        """
        Hi = np.linalg.inv(self.affine())
        return Hi.T @ np.diag([1.0, 1.0, 1.0, -1.0]) @ Hi

    def dual_quadric(self) -> np.ndarray:
        """Dual quadric ``Q* = H diag(1, 1, 1, -1) H^T`` (4x4), proportional to ``inv(Q)``.

        A plane ``pi`` is tangent to the surface iff ``pi^T Q* pi = 0``.
        """
        H = self.affine()
        return H @ np.diag([1.0, 1.0, 1.0, -1.0]) @ H.T

    def shape_matrix(self) -> np.ndarray:
        """``A = R S^2 R^T`` (m^2): the surface is ``(x - c)^T A^-1 (x - c) = 1``."""
        M = self.rotation * self.semi_axes_array[None, :]
        return M @ M.T

    def footprint(self, n: int = 73) -> np.ndarray:
        """The outline of the object seen from above (world ``(x, y)``, metres).

        The orthographic shadow on the ground plane of ``(x - c)^T A^-1 (x - c) <= 1`` is
        the ellipse ``(p - c_xy)^T A_xy^-1 (p - c_xy) = 1`` of the 2x2 block ``A_xy`` of the
        shape matrix (:meth:`shape_matrix`); its points are ``c_xy + L (cos t, sin t)``
        with the Cholesky factor ``L L^T = A_xy``.

        Parameters
        ----------
        n : int
            Number of points, at ``t`` evenly spaced from 0 to ``2 pi`` inclusive (a
            closed polygon: the first point is repeated last); at least 3.

        Returns
        -------
        ndarray, shape (n, 2)
        """
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 3:
            raise SceneError(f"a footprint needs an integer n >= 3 points, got {n!r}")
        L = np.linalg.cholesky(np.asarray(self.shape_matrix())[:2, :2])
        t = np.linspace(0.0, 2.0 * math.pi, int(n))
        out = (np.asarray(self.center)[:2, None] + L @ np.vstack([np.cos(t), np.sin(t)])).T
        out[-1] = out[0]  # closed exactly (sin(2 pi) is not 0 in floating point)
        return out

    def depth_range(self, pose: PlanarPose) -> tuple[float, float]:
        """Smallest and largest depth (metres, along the optical axis) of the surface."""
        z = np.array([math.cos(pose.alpha), math.sin(pose.alpha), 0.0])
        mid = float(z @ (self.center - np.array([pose.x, pose.y, 0.0])))
        half = math.sqrt(float(z @ self.shape_matrix() @ z))
        return mid - half, mid + half

    def contains_point(self, point) -> bool:
        """Whether a world point (metres) lies inside or on the surface."""
        X = np.array([*np.asarray(point, dtype=float)[:3], 1.0])
        return bool(X @ self.quadric() @ X <= 0.0)

    def label(self, index: int | None = None) -> str:
        """A short human-readable name for messages, e.g. ``object 1 (sphere 'ball')``."""
        desc = f"{self.kind} {self.name!r}" if self.name else self.kind
        return f"object {index} ({desc})" if index is not None else desc


@dataclass(frozen=True, eq=False)
class Sphere(_QuadricObject):
    """A sphere.

    Parameters
    ----------
    center : (3,) array_like
        Centre in the world frame, metres.
    radius : float
        Radius, metres, > 0.
    name : str, optional
        A label used in messages.
    albedo : float, optional
        Grey level of the object when rendered, in [0, 1].
    """

    center: np.ndarray
    radius: float
    name: str = ""
    albedo: float = DEFAULT_ALBEDO
    kind: str = field(default="sphere", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vector3("sphere center", self.center))
        r = _real("sphere radius", self.radius)
        if r <= 0.0:
            raise SceneError(f"sphere radius must be positive, got {r}")
        object.__setattr__(self, "radius", r)
        object.__setattr__(self, "albedo", _grey("sphere albedo", self.albedo))
        object.__setattr__(self, "name", str(self.name))

    @property
    def semi_axes_array(self) -> np.ndarray:
        return np.full(3, self.radius)

    def __repr__(self) -> str:
        return f"Sphere(center={self.center.tolist()}, radius={self.radius})"


@dataclass(frozen=True, eq=False)
class Ellipsoid(_QuadricObject):
    """An ellipsoid with semi-axes along its own axes, rotated by a yaw about Z.

    Parameters
    ----------
    center : (3,) array_like
        Centre in the world frame, metres.
    semi_axes : (3,) array_like
        Semi-axes along the object's x, y, z axes (before the yaw), metres, > 0. A
        football lying on the floor is a prolate spheroid, e.g. ``(0.15, 0.11, 0.11)``.
    yaw : float, optional
        Rotation of the object's axes about the world Z axis, radians
        (counter-clockwise seen from above).
    name, albedo
        As for :class:`Sphere`.
    """

    center: np.ndarray
    semi_axes: np.ndarray
    yaw: float = 0.0
    name: str = ""
    albedo: float = DEFAULT_ALBEDO
    kind: str = field(default="ellipsoid", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vector3("ellipsoid center", self.center))
        axes = _vector3("ellipsoid semi_axes", self.semi_axes)
        if np.any(axes <= 0.0):
            raise SceneError(f"ellipsoid semi_axes must be positive, got {axes.tolist()}")
        object.__setattr__(self, "semi_axes", axes)
        object.__setattr__(self, "yaw", _real("ellipsoid yaw", self.yaw))
        object.__setattr__(self, "albedo", _grey("ellipsoid albedo", self.albedo))
        object.__setattr__(self, "name", str(self.name))

    @property
    def semi_axes_array(self) -> np.ndarray:
        return self.semi_axes

    @property
    def rotation(self) -> np.ndarray:
        return _yaw_rotation(self.yaw)

    def __repr__(self) -> str:
        return (f"Ellipsoid(center={self.center.tolist()}, semi_axes={self.semi_axes.tolist()}, "
                f"yaw={self.yaw})")


# --------------------------------------------------------------------------- conics
def _ellipse_distance(y0: np.ndarray, y1: np.ndarray, e0: float, e1: float,
                      iterations: int = 110) -> np.ndarray:
    """Distance from points ``(y0, y1)`` to the axis-aligned ellipse with semi-axes e0 >= e1.

    D. Eberly, "Distance from a point to an ellipse, an ellipsoid, or a hyperellipsoid"
    (2013): with ``t = s + 1`` the closest point ``(r0 y0 / (t + r0 - 1), y1 / t)``,
    ``r0 = (e0 / e1)^2``, solves a monotone scalar equation in ``t``, bisected here in
    ``log t`` (relative precision also for points near the major axis). Points on an
    axis use Eberly's closed forms. ``e0``, ``e1`` may be arrays (one ellipse per point).
    """
    y0 = np.abs(np.asarray(y0, dtype=float))
    y1 = np.abs(np.asarray(y1, dtype=float))
    r0 = (e0 / e1) ** 2
    z0, z1 = y0 / e0, y1 / e1
    g = z0 * z0 + z1 * z1 - 1.0
    gen = (y1 > 0.0) & (y0 > 0.0)
    n0 = r0 * z0
    lo = np.log(np.where(gen, z1, 1.0))
    hi = np.log(np.where(gen, np.where(g < 0.0, 1.0, np.hypot(n0, z1)), 1.0))
    for k in range(iterations):
        last = (lo, hi)
        mid = 0.5 * (lo + hi)
        t = np.exp(mid)
        gs = (n0 / (t + r0 - 1.0)) ** 2 + (z1 / t) ** 2 - 1.0
        pos = gs > 0.0
        lo = np.where(pos, mid, lo)
        hi = np.where(pos, hi, mid)
        # a step that changes no bracket is a fixed point (the next step is the same):
        # stopping there gives the result of all the iterations (about half of them)
        if k % 4 == 3 and np.array_equal(lo, last[0]) and np.array_equal(hi, last[1]):
            break
    t = np.exp(0.5 * (lo + hi))
    x0 = r0 * y0 / (t + r0 - 1.0)
    x1 = y1 / np.where(gen, t, 1.0)
    # on the minor axis (y0 = 0): the co-vertex
    x0 = np.where(y0 == 0.0, 0.0, x0)
    x1 = np.where(y0 == 0.0, e1, x1)
    # on the major axis (y1 = 0): interior points near the centre have an off-axis foot
    denom = e0 * e0 - e1 * e1
    on_major = (y1 == 0.0) & (y0 > 0.0)
    inner = on_major & (e0 * y0 < denom)
    xde0 = np.where(inner, e0 * y0 / np.where(denom > 0.0, denom, 1.0), 1.0)
    x0 = np.where(on_major, np.where(inner, e0 * xde0, e0), x0)
    x1 = np.where(on_major, np.where(inner, e1 * np.sqrt(np.maximum(1.0 - xde0**2, 0.0)), 0.0),
                  x1)
    return np.hypot(x0 - y0, x1 - y1)


class Conic:
    """A conic ``x^T C x = 0`` in pixel coordinates (homogeneous ``x = (u, v, 1)``).

    For an ellipse (the apparent contour of an object in front of the camera) the
    matrix is normalised to ``f(u, v) = (x - x0)^T A (x - x0) - 1`` with ``A``
    positive definite: ``f < 0`` inside, ``f = 0`` on the curve.

    Parameters
    ----------
    matrix : (3, 3) array_like
        Symmetric conic matrix, pixels. Any non-zero scale and sign.
    """

    def __init__(self, matrix) -> None:
        C = np.asarray(matrix, dtype=float)
        if C.shape != (3, 3) or not np.all(np.isfinite(C)):
            raise SceneError(f"a conic matrix must be a finite 3x3 array, got shape {C.shape}")
        C = 0.5 * (C + C.T)
        A = C[:2, :2]
        det_a = float(np.linalg.det(A))
        self._is_ellipse = det_a > 0.0
        if self._is_ellipse:
            if A[0, 0] < 0.0:
                C = -C
            A = C[:2, :2]
            x0 = -np.linalg.solve(A, C[:2, 2])
            k = float(x0 @ A @ x0 - C[2, 2])  # f(x) = (x-x0)^T A (x-x0) - k
            self._is_ellipse = k > 0.0
            if self._is_ellipse:
                C = C / k
        else:
            C = C / np.linalg.norm(C)
        self._C = C

    # ---------------------------------------------------------------- basic forms
    @property
    def matrix(self) -> np.ndarray:
        """The 3x3 symmetric conic matrix (pixels)."""
        return self._C.copy()

    @property
    def dual(self) -> np.ndarray:
        """The dual conic ``C* = inv(C)`` (3x3): lines ``l`` tangent iff ``l^T C* l = 0``."""
        return np.linalg.inv(self._C)

    @property
    def is_ellipse(self) -> bool:
        """True for a real, non-degenerate ellipse."""
        return self._is_ellipse

    def _require_ellipse(self) -> None:
        if not self._is_ellipse:
            raise SceneError("the conic is not a real ellipse")

    @property
    def center(self) -> np.ndarray:
        """Centre ``(u, v)`` of the ellipse, pixels."""
        self._require_ellipse()
        return -np.linalg.solve(self._C[:2, :2], self._C[:2, 2])

    def _axes(self) -> tuple[np.ndarray, np.ndarray]:
        """Semi-axes (major, minor), pixels, and the rotation whose columns are their axes."""
        lam, V = np.linalg.eigh(self._C[:2, :2])  # ascending: major axis first
        if np.linalg.det(V) < 0.0:
            V[:, 1] = -V[:, 1]
        return 1.0 / np.sqrt(lam), V

    @property
    def semi_axes(self) -> tuple[float, float]:
        """``(a, b)``: major and minor semi-axes, pixels."""
        self._require_ellipse()
        ax, _ = self._axes()
        return float(ax[0]), float(ax[1])

    @property
    def angle(self) -> float:
        """Angle of the major axis from the u axis (towards v), radians in (-pi/2, pi/2]."""
        self._require_ellipse()
        _, V = self._axes()
        a = math.atan2(V[1, 0], V[0, 0])
        if a <= -math.pi / 2:
            a += math.pi
        elif a > math.pi / 2:
            a -= math.pi
        return a

    @property
    def area(self) -> float:
        """Area enclosed, square pixels."""
        a, b = self.semi_axes
        return math.pi * a * b

    def __call__(self, u, v) -> np.ndarray:
        """The normalised algebraic value ``f(u, v)`` (negative inside)."""
        u = np.asarray(u, dtype=float)
        v = np.asarray(v, dtype=float)
        C = self._C
        return (C[0, 0] * u * u + 2 * C[0, 1] * u * v + C[1, 1] * v * v
                + 2 * C[0, 2] * u + 2 * C[1, 2] * v + C[2, 2])

    def contains(self, u, v) -> np.ndarray | bool:
        """Whether pixel points lie strictly inside the ellipse (vectorised)."""
        self._require_ellipse()
        inside = self(u, v) < 0.0
        return bool(inside) if np.ndim(inside) == 0 else inside

    # ---------------------------------------------------------------- geometry
    def sample(self, n: int = 200) -> np.ndarray:
        """``n`` points around the ellipse, pixels, shape ``(n, 2)``.

        Equally spaced in the ellipse's eccentric angle, starting at an end of the major
        axis, ordered so that the shoelace area in ``(u, v)`` coordinates is positive
        (the orientation of every contour in epiopt), first point not repeated.
        """
        self._require_ellipse()
        n = int(n)
        if n < 3:
            raise SceneError(f"need at least 3 sample points, got {n}")
        ax, V = self._axes()
        t = 2.0 * np.pi * np.arange(n) / n
        circle = np.stack([ax[0] * np.cos(t), ax[1] * np.sin(t)])
        return (self.center[:, None] + V @ circle).T

    def distance(self, points, signed: bool = False) -> np.ndarray:
        """Exact Euclidean distance (pixels) from points ``(..., 2)`` to the ellipse.

        With ``signed=True`` points inside get negative distances.
        """
        self._require_ellipse()
        p = np.asarray(points, dtype=float)
        if p.shape[-1] != 2:
            raise SceneError(f"points must have shape (..., 2), got {p.shape}")
        ax, V = self._axes()
        local = (p - self.center) @ V  # coordinates along (major, minor)
        d = _ellipse_distance(local[..., 0], local[..., 1], float(ax[0]), float(ax[1]))
        if signed:
            d = np.where(self(p[..., 0], p[..., 1]) < 0.0, -d, d)
        return d

    def bbox(self) -> tuple[float, float, float, float]:
        """Tight bounding box ``(u_min, u_max, v_min, v_max)``, pixels, from the dual conic.

        The vertical tangent lines ``u = c`` are ``l = (1, 0, -c)`` with ``l^T C* l = 0``.
        """
        self._require_ellipse()
        D = self.dual
        out = []
        for i in (0, 1):
            # l = e_i - c e_3: D_ii - 2 c D_i3 + c^2 D_33 = 0
            a, b, c = D[2, 2], -2.0 * D[i, 2], D[i, i]
            disc = math.sqrt(max(b * b - 4 * a * c, 0.0))
            r1, r2 = (-b - disc) / (2 * a), (-b + disc) / (2 * a)
            out.extend(sorted((r1, r2)))
        return out[0], out[1], out[2], out[3]

    def __repr__(self) -> str:
        if self._is_ellipse:
            u, v = self.center
            a, b = self.semi_axes
            return f"Conic(ellipse centre=({u:.3f}, {v:.3f}), semi_axes=({a:.3f}, {b:.3f}))"
        return f"Conic({self._C.tolist()})"

    @classmethod
    def from_ellipse(cls, u: float, v: float, a: float, b: float, angle: float) -> Conic:
        """The ellipse of centre ``(u, v)``, semi-axes ``a``, ``b`` (pixels), and ``angle``.

        ``angle`` (radians) turns the ``a`` axis from the u axis towards v. The matrix is
        ``[[A, -A c], [-(A c)^T, c^T A c - 1]]`` with ``A = R diag(1/a^2, 1/b^2) R^T``.
        """
        if not (a > 0.0 and b > 0.0):
            raise SceneError(f"semi-axes must be positive, got {a!r}, {b!r}")
        co, si = math.cos(angle), math.sin(angle)
        R = np.array([[co, -si], [si, co]])
        A = R @ np.diag([1.0 / a**2, 1.0 / b**2]) @ R.T
        c = np.array([u, v], dtype=float)
        m = np.zeros((3, 3))
        m[:2, :2] = A
        m[:2, 2] = m[2, :2] = -A @ c
        m[2, 2] = c @ A @ c - 1.0
        return cls(m)


def image_conic(camera: Camera, pose: PlanarPose, obj: _QuadricObject) -> Conic:
    """The exact apparent contour of one object: ``C = inv(P Q* P^T)`` (no checks)."""
    P = projection_matrix(camera, pose)
    Cstar = P @ obj.dual_quadric() @ P.T
    return Conic(np.linalg.inv(Cstar))


# --------------------------------------------------------------------------- scene
@dataclass(frozen=True)
class ObjectView:
    """How one object appears from one pose (see :meth:`Scene.visibility`).

    Attributes
    ----------
    index : int
        Position of the object in the scene.
    conic : Conic
        Its exact apparent contour, pixels.
    bbox : tuple
        ``(u_min, u_max, v_min, v_max)`` of the contour, pixels.
    inside : bool
        The whole contour lies in the image, at least ``margin`` pixels from its border
        (the image covers ``[-0.5, width - 0.5] x [-0.5, height - 0.5]``; pixel centres
        are at integer coordinates, as in OpenCV).
    depth : float
        Depth of the object's centre along the optical axis, metres.
    """

    index: int
    conic: Conic
    bbox: tuple[float, float, float, float]
    inside: bool
    depth: float


@dataclass(frozen=True)
class Visibility:
    """Whether every object of a scene is fully visible, unoccluded and separated.

    Attributes
    ----------
    objects : list of ObjectView
    gaps : dict
        ``{(i, j): gap}``: the smallest distance (pixels) between the contours of
        objects ``i < j``, negative when they overlap (one occludes the other, or
        their silhouettes merge in the image).
    problems : list of str
        Human-readable problems (empty when everything is fine).
    """

    objects: list[ObjectView]
    gaps: dict[tuple[int, int], float]
    problems: list[str]

    @property
    def ok(self) -> bool:
        return not self.problems


def _min_gap(c1: Conic, c2: Conic, n: int = 256) -> float:
    """Smallest distance between two ellipses (pixels), negative if they overlap.

    An overlap's value is minus the depth of the deepest point of either contour inside
    the other: a contour wholly inside the other (a hidden object) is as negative as the
    inner contour lies deep, not the (positive) distance of the outer one from it.
    """
    p1, p2 = c1.sample(n), c2.sample(n)
    if np.any(c2.contains(p1[:, 0], p1[:, 1])) or np.any(c1.contains(p2[:, 0], p2[:, 1])):
        d = max(np.max(-c2.distance(p1, signed=True)), np.max(-c1.distance(p2, signed=True)))
        return -float(d)
    if c1.contains(*c2.center) or c2.contains(*c1.center):
        return -1.0
    return float(np.min(_distances([(c2, p1), (c1, p2)])))


def _distances(pairs) -> np.ndarray:
    """:meth:`Conic.distance` of several ``(conic, points (n, 2))`` pairs, concatenated.

    One batched :func:`_ellipse_distance` for all of them (the same numbers).
    """
    y0, y1, e0, e1 = [], [], [], []
    for c, p in pairs:
        ax, V = c._axes()
        local = (p - c.center) @ V
        y0.append(local[:, 0])
        y1.append(local[:, 1])
        e0.append(np.full(len(p), float(ax[0])))
        e1.append(np.full(len(p), float(ax[1])))
    return _ellipse_distance(*(np.concatenate(a) for a in (y0, y1, e0, e1)))


@dataclass(frozen=True)
class Scene:
    """A camera and smooth objects in the world frame.

    Parameters
    ----------
    camera : Camera
        Intrinsics and image size.
    objects : sequence of Sphere or Ellipsoid
        The objects, in a fixed order (the order of :meth:`apparent_contours`).
    background : float, optional
        Grey level of the background in rendered images, [0, 1].
    name, description : str, optional
        Free text (from the scene file).
    """

    camera: Camera
    objects: tuple
    background: float = DEFAULT_BACKGROUND
    name: str = ""
    description: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.camera, Camera):
            raise SceneError(f"scene camera must be an epiopt Camera, got {self.camera!r}")
        objs = tuple(self.objects)
        for i, o in enumerate(objs):
            if not isinstance(o, _QuadricObject):
                raise SceneError(f"scene object {i} must be a Sphere or an Ellipsoid, got {o!r}")
        object.__setattr__(self, "objects", objs)
        object.__setattr__(self, "background", _grey("scene background", self.background))

    def __len__(self) -> int:
        return len(self.objects)

    def _check_in_front(self, pose: PlanarPose, index: int, obj: _QuadricObject) -> None:
        zmin, zmax = obj.depth_range(pose)
        where = f"from pose (x={pose.x:.4g} m, y={pose.y:.4g} m, alpha={pose.alpha_deg:.4g} deg)"
        if obj.contains_point((pose.x, pose.y, 0.0)):
            raise SceneError(f"{obj.label(index)}: the camera centre is inside it {where}")
        if zmax <= 0.0:
            raise SceneError(f"{obj.label(index)} is behind the camera {where}")
        if zmin <= 0.0:
            raise SceneError(
                f"{obj.label(index)} straddles the camera plane {where} (depths "
                f"{zmin:.3g} to {zmax:.3g} m): its apparent contour is not a closed curve"
            )

    def apparent_contours(self, pose: PlanarPose) -> list[Conic]:
        """The exact apparent contour of every object, in scene order.

        ``C* = P Q* P^T`` and ``C = inv(C*)`` (pixels). Objects outside the image
        still get their (exact) conic; use :meth:`visibility` to check the image.

        Raises
        ------
        SceneError
            for an object behind the camera, straddling the plane through the camera
            centre parallel to the image plane, or containing the camera centre.
        """
        return [self.apparent_contour(pose, i) for i in range(len(self.objects))]

    def apparent_contour(self, pose: PlanarPose, index: int) -> Conic:
        """The exact apparent contour of object ``index`` (see :meth:`apparent_contours`)."""
        if not isinstance(pose, PlanarPose) or pose.is_symbolic:
            raise SceneError(f"pose must be a numeric PlanarPose, got {pose!r}")
        obj = self.objects[index]
        self._check_in_front(pose, index, obj)
        conic = image_conic(self.camera, pose, obj)
        if not conic.is_ellipse:  # pragma: no cover - excluded by the check above
            raise SceneError(f"{obj.label(index)} does not project to an ellipse")
        return conic

    def visibility(self, pose: PlanarPose, margin: float = 1.0, min_gap: float = 2.0,
                   ) -> Visibility:
        """Check that every object is fully in the image, unoccluded and separated.

        Parameters
        ----------
        pose : PlanarPose
        margin : float
            Required distance (pixels) between each contour and the image border.
        min_gap : float
            Required distance (pixels) between the contours of any two objects.

        Raises
        ------
        SceneError
            as :meth:`apparent_contours` (an object behind the camera).
        """
        conics = self.apparent_contours(pose)
        cam = self.camera
        z = np.array([math.cos(pose.alpha), math.sin(pose.alpha), 0.0])
        views, problems = [], []
        for i, (obj, c) in enumerate(zip(self.objects, conics, strict=True)):
            bb = c.bbox()
            inside = (bb[0] >= -0.5 + margin and bb[1] <= cam.width - 0.5 - margin
                      and bb[2] >= -0.5 + margin and bb[3] <= cam.height - 0.5 - margin)
            if not inside:
                out = (bb[1] < -0.5 or bb[0] > cam.width - 0.5
                       or bb[3] < -0.5 or bb[2] > cam.height - 0.5)
                problems.append(
                    f"{obj.label(i)} is {'outside' if out else 'partly outside'} the "
                    f"{cam.width}x{cam.height} image (u {bb[0]:.1f}..{bb[1]:.1f}, "
                    f"v {bb[2]:.1f}..{bb[3]:.1f} px, margin {margin} px)")
            depth = float(z @ (obj.center - np.array([pose.x, pose.y, 0.0])))
            views.append(ObjectView(i, c, tuple(float(b) for b in bb), bool(inside), depth))
        gaps = {}
        for i in range(len(conics)):
            for j in range(i + 1, len(conics)):
                g = _min_gap(conics[i], conics[j])
                gaps[(i, j)] = g
                if g < min_gap:
                    what = "overlap in the image (occlusion)" if g < 0 else "are too close"
                    problems.append(
                        f"{self.objects[i].label(i)} and {self.objects[j].label(j)} {what}: "
                        f"gap {g:.2f} px < {min_gap} px")
        return Visibility(views, gaps, problems)

    def check_visible(self, pose: PlanarPose, margin: float = 1.0, min_gap: float = 2.0,
                      ) -> list[Conic]:
        """The apparent contours, or :class:`SceneError` listing what :meth:`visibility` found."""
        vis = self.visibility(pose, margin=margin, min_gap=min_gap)
        if not vis.ok:
            raise SceneError("; ".join(vis.problems))
        return [v.conic for v in vis.objects]


# --------------------------------------------------------------------------- files
_FILES = tables.TomlFiles("scene", ("data", "scenes"), SceneError, "{name}.toml (shipped)")
_TOP_KEYS = (("camera", "objects"), ("name", "description", "render"))  # required, optional
_CAMERA_KEYS = ("fu", "fv", "u0", "v0", "width", "height")
_RENDER_KEYS = ("background",)
_OBJECT_KEYS = {  # kind: required, optional keys
    "sphere": (("kind", "center", "radius"), ("name", "albedo")),
    "ellipsoid": (("kind", "center", "semi_axes"), ("name", "albedo", "yaw_deg")),
}


def camera_from_table(table: tables.Table) -> Camera:
    """The :class:`~epiopt.geometry.Camera` of a ``[camera]`` table (all six keys).

    Parameters
    ----------
    table : epiopt.tables.Table
        The table, its place in messages and the error class to raise (scene and
        scenario files both have one).
    """
    table.check_keys(_CAMERA_KEYS)
    camera = table.build(Camera, **{k: table.read(k, tables.real()) for k in _CAMERA_KEYS})
    table.build(check_principal_point, camera.principal_point, (camera.width, camera.height))
    return camera


def _object(table: tables.Table) -> Sphere | Ellipsoid:
    kind = table.data.get("kind")
    if kind is None:
        raise table.error(f"{table.where}: missing key 'kind' (one of {sorted(_OBJECT_KEYS)})")
    if not isinstance(kind, str) or kind not in _OBJECT_KEYS:
        raise table.error(f"{table.where}: unknown kind {kind!r}"
                          f"{tables.did_you_mean(kind, _OBJECT_KEYS)}; "
                          f"allowed: {', '.join(sorted(_OBJECT_KEYS))}")
    table.check_keys(*_OBJECT_KEYS[kind])
    name = table.get("name", tables.string(), "")
    albedo = table.data.get("albedo", DEFAULT_ALBEDO)
    if kind == "sphere":
        return table.build(Sphere, table.data["center"], table.data["radius"], name=name,
                           albedo=albedo)
    yaw = math.radians(table.get("yaw_deg", tables.real(), 0.0))
    return table.build(Ellipsoid, table.data["center"], table.data["semi_axes"], yaw=yaw,
                       name=name, albedo=albedo)


def scene_from_dict(data: dict, source: str = "scene") -> Scene:
    """Build a :class:`Scene` from the parsed contents of a scene file (see module doc).

    Parameters
    ----------
    data : dict
        The TOML document as a dict.
    source : str
        Name used in error messages (the file name).
    """
    top = tables.Table(data, source, SceneError)
    top.check_keys(*_TOP_KEYS)
    camera = camera_from_table(top.table("camera"))
    background = DEFAULT_BACKGROUND
    if "render" in top:
        render = top.table("render")
        render.check_keys(optional=_RENDER_KEYS)
        background = render.get("background", tables.grey(), background)
    objs_t = data["objects"]
    if not isinstance(objs_t, list) or not all(isinstance(o, dict) for o in objs_t):
        raise SceneError(f"{source}: objects must be an array of tables ([[objects]])")
    if not objs_t:
        raise SceneError(f"{source}: the scene has no [[objects]]")
    objects = tuple(_object(tables.Table(o, f"{source} [[objects]] #{i}", SceneError))
                    for i, o in enumerate(objs_t))
    name = top.get("name", tables.string(), "")
    description = top.get("description", tables.string(), "")
    return Scene(camera, objects, background=background, name=name, description=description)


def shipped_scenes() -> list[str]:
    """Names of the scene files shipped with epiopt (``load_scene(name)`` loads one)."""
    return _FILES.names()


def load_scene(path) -> Scene:
    """Load a scene from a TOML file (format in the module docstring).

    Parameters
    ----------
    path : str or Path
        A file, or the name of a shipped scene (``"default"``, ``"circular"``).

    Raises
    ------
    SceneError
        for a missing or unreadable file, invalid TOML, or a malformed scene.
    """
    file = _FILES.load(path)
    return scene_from_dict(file.data, file.source)


def paper_poses() -> dict[str, PlanarPose]:
    """The poses of the paper's experiments in the world frame of the shipped scenes.

    Returns
    -------
    dict
        ``"desired"``: ``(1, 0, 180 deg)``; ``"initial_circular"``: the desired pose
        rotated by -60 deg about the centre of the 1 m circle, ``(0.5, -0.866, 120 deg)``
        (Section 6.1.1); ``"initial_general"``: that pose moved 1 m back along its optical
        axis, ``(1, -1.732, 120 deg)`` (Section 6.1.2). Exact values (``sqrt(3)``, not
        1.732).
    """
    r3 = math.sqrt(3.0)
    return {
        "desired": PlanarPose(1.0, 0.0, math.pi),
        "initial_circular": PlanarPose(0.5, -0.5 * r3, 2.0 * math.pi / 3.0),
        "initial_general": PlanarPose(1.0, -r3, 2.0 * math.pi / 3.0),
    }


def default_scene() -> Scene:
    """The package's default scene: the paper's football and sphere (``default.toml``)."""
    return load_scene("default")
