r"""Image moments of the objects' contours and a servo law on them (the final approach).

Near the goal the epipoles go to infinity and carry the estimator's bias; the images
themselves do not: at the goal every object's image moments equal the desired image's.
This module turns the fitted closed B-splines (:mod:`epiopt.contours`) of a view into
per-object moments and drives them to the desired image's.

Moments (pixels)
    Per object, the area ``A`` enclosed by its spline (:attr:`ClosedBSpline.area`, exact)
    and the centroid ``(u, v)`` of the region (Green's theorem on the polygon of
    :meth:`ClosedBSpline.sample`): :func:`spline_moments`, rows ``[A, u, v]``.
Features
    ``s = [u_i - u0, v_i - v0, g_i]`` per object (:func:`features`), pixels, with the
    size ``g = sqrt(A) (1 + x^2 + y^2)^(-1/4)`` (``x = (u - u0) / fu``, ``y = (v - v0) / fv``):
    a sphere of radius ``R`` at depth ``Z`` has ``A = pi fu fv R^2 D / Z^3`` to
    ``O((R/D)^2)`` (``D`` its distance; the off-axis image is stretched by
    ``1 / cos(theta)^3``), so ``g = sqrt(pi fu fv) R / Z``, a function of the depth only.
Interaction matrix (:func:`interaction_matrix`)
    For a point-like object at ``(X, Z)`` in the camera (``X`` along the image right,
    ``Z`` the depth along the optical axis, metres; its height fixed) and a camera moving
    with the velocity ``(v_x, v_z, omega)`` (lateral along the image right, forward along
    the optical axis, m/s; yaw rate, counter-clockwise, rad/s), ``dX/dt = -v_x + omega Z``
    and ``dZ/dt = -v_z - omega X``. From ``u - u0 = fu X / Z``, ``v - v0 = fv Y / Z`` and
    ``g = sqrt(pi fu fv) R / Z``:

    .. math::

        \frac{d(u - u_0)}{dt} &= -\frac{f_u}{Z} v_x + \frac{f_u X}{Z^2} v_z
                                 + f_u \left(1 + \frac{X^2}{Z^2}\right) \omega, \\
        \frac{d(v - v_0)}{dt} &= \frac{v - v_0}{Z} (v_z + X \omega), \qquad
        \frac{dg}{dt} = \frac{g}{Z} (v_z + X \omega).

    Two objects give six features for the three degrees of freedom.
Objects in the camera (:func:`object_points`)
    The centroid columns of two frames of the run, at their odometry poses, triangulated
    by :func:`epiopt.landmarks.triangulate`: the servo keeps every frame's pose and
    moments until it locates the objects from the current frame and the kept one farthest
    from it (:meth:`MomentsServo.locate`). The objects' ``(X, Z)`` at a pose follow from
    their located positions (:func:`camera_coordinates`).
The law (:class:`MomentsServo`, holonomic robot)
    ``(v_x, v_z, omega) = -gain pinv(L) (s - s*)``, mapped to the world velocity
    ``v_x x_c + v_z z_c`` with the camera axes of :mod:`epiopt.geometry` (optical axis
    ``z_c = (cos alpha, sin alpha)``, image right ``x_c = (sin alpha, -cos alpha)``).

Numbers only (numpy).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .errors import DegenerateGeometryError, EpioptError, ScenarioError
from .landmarks import triangulate

__all__ = [
    "MomentsServo",
    "camera_coordinates",
    "camera_to_world",
    "features",
    "interaction_matrix",
    "object_points",
    "spline_moments",
]

#: Samples per control point of the polygon whose centroid is the region's.
CENTROID_SAMPLES = 64

#: Least angle between the two rays of an object's triangulation, degrees: an exact
#: centroid's column fixes its ray to ~1e-4 deg, so 0.1 deg gives depths to a few per cent.
MIN_PARALLAX_DEG = 0.1


def spline_moments(splines: Sequence) -> np.ndarray:
    """Per-object image moments ``[A px^2, u px, v px]`` of closed B-splines, shape (n, 3).

    ``A`` is the enclosed area (:attr:`epiopt.contours.ClosedBSpline.area`, its absolute
    value), ``(u, v)`` the centroid of the enclosed region (Green's theorem on
    ``CENTROID_SAMPLES`` samples per control point).
    """
    rows = []
    for spline in splines:
        p = spline.sample(CENTROID_SAMPLES * spline.n_ctrl)
        q = np.roll(p, -1, axis=0)
        cross = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
        a_poly = 0.5 * float(cross.sum())
        if a_poly == 0.0:
            raise DegenerateGeometryError("a contour encloses no area")
        c = ((p + q) * cross[:, None]).sum(axis=0) / (6.0 * a_poly)
        rows.append([abs(float(spline.area)), float(c[0]), float(c[1])])
    return np.array(rows, dtype=float).reshape(-1, 3)


def features(moments, principal_point, focal) -> np.ndarray:
    """The feature vector ``[u_i - u0, v_i - v0, g_i]`` (pixels), object by object.

    ``moments``: rows ``[A px^2, u px, v px]`` (:func:`spline_moments`);
    ``principal_point``: ``(u0, v0)``; ``focal``: ``(fu, fv)``, pixels. ``g`` is the size
    of the module docstring.
    """
    m = np.asarray(moments, dtype=float).reshape(-1, 3)
    du, dv = m[:, 1] - principal_point[0], m[:, 2] - principal_point[1]
    g = np.sqrt(m[:, 0]) * (1.0 + (du / focal[0]) ** 2 + (dv / focal[1]) ** 2) ** -0.25
    return np.column_stack([du, dv, g]).ravel()


def interaction_matrix(moments, principal_point, focal, X, Z) -> np.ndarray:
    """``L = ds / d(v_x, v_z, omega)`` of :func:`features`, shape (3 n, 3) (module docstring).

    Parameters
    ----------
    moments : (n, 3) rows ``[A px^2, u px, v px]`` of the view (the ``v`` and ``g`` rows
        scale with them).
    principal_point : ``(u0, v0)``; focal : ``(fu, fv)``, pixels.
    X, Z : (n,) each object's lateral position (image right) and depth in the camera, m.
    """
    s = features(moments, principal_point, focal).reshape(-1, 3)
    X, Z = np.asarray(X, dtype=float), np.asarray(Z, dtype=float)
    if np.any(~(Z > 0)):
        raise DegenerateGeometryError("an object is not in front of the camera (depth <= 0)")
    fu = float(focal[0])
    rows = []
    for (_du, dv, g), x, z in zip(s, X, Z, strict=True):
        rows.append([-fu / z, fu * x / z ** 2, fu * (1.0 + (x / z) ** 2)])
        rows.append([0.0, dv / z, dv * x / z])
        rows.append([0.0, g / z, g * x / z])
    return np.array(rows, dtype=float).reshape(-1, 3)


def _pose(pose) -> tuple[float, float, float]:
    if hasattr(pose, "alpha"):
        return float(pose.x), float(pose.y), float(pose.alpha)
    return float(pose[0]), float(pose[1]), float(pose[2])


def camera_coordinates(pose, points) -> tuple[np.ndarray, np.ndarray]:
    """``(X, Z)`` of world points ``(n, 2)`` (metres) in the camera at ``pose``: along the
    image right ``(sin alpha, -cos alpha)`` and the optical axis ``(cos alpha, sin alpha)``."""
    x, y, a = _pose(pose)
    d = np.asarray(points, dtype=float).reshape(-1, 2) - [x, y]
    return d @ [math.sin(a), -math.cos(a)], d @ [math.cos(a), math.sin(a)]


def camera_to_world(pose, velocity) -> tuple[float, float, float]:
    """World velocity ``(u_x, u_y, omega)`` of the camera velocity ``(v_x, v_z, omega)``."""
    a = _pose(pose)[2]
    vx, vz, w = (float(v) for v in velocity)
    return (vx * math.sin(a) + vz * math.cos(a), -vx * math.cos(a) + vz * math.sin(a), w)


def object_points(pose_1, moments_1, pose_2, moments_2, u0: float, fu: float,
                  min_angle_deg: float = 0.5) -> np.ndarray:
    """Each object's position in the plane (metres, ``(n, 2)``) from its centroid column in
    two views (:func:`epiopt.landmarks.triangulate`).

    Raises
    ------
    DegenerateGeometryError
        when a pair of rays has too little parallax or meets behind a camera.
    """
    m1 = np.asarray(moments_1, dtype=float).reshape(-1, 3)
    m2 = np.asarray(moments_2, dtype=float).reshape(-1, 3)
    if m1.shape != m2.shape:
        raise DegenerateGeometryError(f"the views show {len(m1)} and {len(m2)} objects")
    out = []
    for a, b in zip(m1, m2, strict=True):
        point, z1, z2 = triangulate(pose_1, a[1], pose_2, b[1], u0, fu, min_angle_deg)
        if not (z1 > 0 and z2 > 0):
            raise DegenerateGeometryError("a triangulated object is behind a camera")
        out.append(point)
    return np.array(out)


class MomentsServo:
    """The final approach on the image moments: see the module docstring (the law for the
    holonomic robot; :meth:`goal` for the unicycle's MPC).

    Parameters
    ----------
    desired_moments : (n, 3) rows ``[A, u, v]`` of the desired image.
    principal_point : ``(u0, v0)`` the pipeline assumes, pixels.
    focal : ``(fu, fv)``, pixels.
    gain : float
        1/s: the features tend to the desired ones as ``exp(-gain t)`` (between frames the
        command is held).
    min_angle_deg : float
        Least parallax of a triangulation (:func:`object_points`).

    Attributes
    ----------
    engaged : bool
        The law has taken over (set by the loop).
    guide : ndarray or None
        The last :meth:`goal` the loop's MPC follows (set by the loop; None before).
    points : (n, 2) array or None
        The objects' positions in the odometry frame, once triangulated (metres).
    """

    def __init__(self, desired_moments, principal_point, focal, gain: float,
                 min_angle_deg: float = MIN_PARALLAX_DEG) -> None:
        self.desired = np.asarray(desired_moments, dtype=float).reshape(-1, 3)
        self.principal_point = (float(principal_point[0]), float(principal_point[1]))
        self.focal = (float(focal[0]), float(focal[1]))
        self.gain = float(gain)
        self.min_angle_deg = float(min_angle_deg)
        self.s_star = features(self.desired, self.principal_point, self.focal)
        self.engaged = False
        self.guide: np.ndarray | None = None  # the last :meth:`goal` a controller follows
        self.points: np.ndarray | None = None
        self._views: list = []  # (pose, moments) of the frames kept for locate

    @classmethod
    def for_model(cls, model, camera, gain: float,
                  min_angle_deg: float = MIN_PARALLAX_DEG) -> MomentsServo:
        """The servo of a measurement model that gives the desired image's moments
        (``model.moments_d``, :class:`epiopt.measurement.ContourMeasurement`) and the
        principal point it assumes; :class:`~epiopt.errors.ScenarioError` otherwise."""
        desired = getattr(model, "moments_d", None)
        if desired is None:
            raise ScenarioError('[servo] final_cue = "moments" needs a measurement that gives '
                                "the contours' image moments (contours or image; moments_d)")
        pp = getattr(model, "principal_point", camera.principal_point)
        return cls(desired, pp, (camera.fu, camera.fv), gain, min_angle_deg)

    def observe(self, pose, moments) -> None:
        """Keep a frame's odometry pose and moments (the views :meth:`locate` triangulates
        from); ``moments`` None (no contours) is ignored."""
        if moments is not None and self.points is None:
            self._views.append((_pose(pose), np.asarray(moments, dtype=float).reshape(-1, 3)))

    def locate(self, pose, moments) -> bool:
        """Triangulate the objects (once) from this frame and the kept frame farthest from
        it that gives parallax (odometry poses); True when :attr:`points` are known.

        The tracked goal with the desired image is not used: near the goal its heading can
        be off by degrees (the bias this final approach removes), which misplaces the
        objects by metres.
        """
        if self.points is not None:
            return True
        here = _pose(pose)
        m = np.asarray(moments, dtype=float).reshape(-1, 3)
        order = sorted(self._views, key=lambda v: -math.hypot(v[0][0] - here[0],
                                                              v[0][1] - here[1]))
        for other, m_other in order:
            if m_other.shape != m.shape:
                continue
            try:
                self.points = object_points(other, m_other, here, m, self.principal_point[0],
                                            self.focal[0], self.min_angle_deg)
            except EpioptError:
                continue
            self._views.clear()
            return True
        return False

    def error(self, moments) -> np.ndarray:
        """``s - s*`` of a view's moments, pixels."""
        return features(moments, self.principal_point, self.focal) - self.s_star

    def camera_velocity(self, pose, moments) -> np.ndarray:
        """``(v_x m/s, v_z m/s, omega rad/s) = -gain pinv(L) (s - s*)`` at ``pose``
        (odometry) with the view's ``moments``; needs :attr:`points`."""
        if self.points is None:
            raise DegenerateGeometryError("the objects have not been located")
        m = np.asarray(moments, dtype=float).reshape(-1, 3)
        if m.shape != self.desired.shape:
            raise DegenerateGeometryError(f"the view shows {len(m)} objects, the desired "
                                          f"image {len(self.desired)}")
        X, Z = camera_coordinates(pose, self.points)
        L = interaction_matrix(m, self.principal_point, self.focal, X, Z)
        return -self.gain * np.linalg.pinv(L) @ self.error(m)

    def goal(self, pose, moments) -> np.ndarray:
        """The pose where the view's features would be the desired image's, to first order:
        ``pose`` (odometry) moved by the camera displacement ``-pinv(L) (s - s*)``
        (:meth:`camera_velocity` over ``1 / gain`` seconds), ``[x m, y m, alpha rad]``.
        What the moments tell a controller that cannot follow their velocity (the
        unicycle's MPC); needs :attr:`points`."""
        d = camera_to_world(pose, self.camera_velocity(pose, moments) / self.gain)
        return np.asarray(_pose(pose), dtype=float) + np.asarray(d, dtype=float)

    def command(self, pose, moments) -> tuple[float, float, float]:
        """The world velocity ``(u_x m/s, u_y m/s, omega rad/s)`` of :meth:`camera_velocity`."""
        return camera_to_world(pose, self.camera_velocity(pose, moments))

    def try_command(self, pose, moments) -> tuple[float, float, float] | None:
        """:meth:`command`, or None without ``moments`` or when it cannot be computed (the
        objects not located, a view with other objects, an object behind the camera)."""
        if moments is None:
            return None
        try:
            return tuple(float(v) for v in self.command(pose, moments))
        except EpioptError:
            return None
