r"""Cameras, planar poses and the exact epipolar geometry of two planar views.

Conventions (used everywhere in epiopt; the README repeats them)
----------------------------------------------------------------
World frame
    X and Y span the motion plane, Z points up. Every camera centre lies in the plane
    Z = 0, so objects on a floor below the camera have negative Z. Metres.
Planar pose ``(x, y, alpha)``
    Camera centre ``(x, y, 0)`` and heading ``alpha``: the angle of the optical axis
    from the world X axis, counter-clockwise (seen from above) positive, radians.
Camera frame (as in OpenCV)
    ``z_c = (cos alpha, sin alpha, 0)`` is the optical axis, ``x_c = (sin alpha,
    -cos alpha, 0)`` points to the image right, ``y_c = z_c x x_c = (0, 0, -1)`` points
    to the image bottom (down in the world). A camera-frame point ``(x, y, z)``
    projects to pixels ``u = fu x / z + u0``, ``v = fv y / z + v0``.
Epipoles
    ``e_a`` is the image of the desired centre in the actual camera, ``e_d`` the image
    of the actual centre in the desired camera. For planar motion both lie on the
    horizon ``v = v0``. Their displacements Eq. (8) are ``de = u_e - u0`` (pixels),
    and the inverse displacements ``rho = 1 / de`` (1/pixel) are finite, and zero,
    when an epipole is at infinity.
Relative configuration ``(theta, p)``
    ``theta = alpha_d - alpha_a`` wrapped to (-pi, pi] is the angle between the optical
    axes; ``o`` is the point where the two optical axes meet, ``r_act`` and ``r_des``
    the signed distances of the centres from ``o`` measured against the viewing
    direction (positive when ``o`` is in front of the camera), and ``p = r_act /
    r_des``. For the circular configuration of the paper's Fig. 3 and Fig. 9 (both
    cameras on a circle about ``o``, looking at ``o``, at polar angles ``phi_a`` and
    ``phi_d``) this gives ``theta = phi_d - phi_a`` and ``p = 1``.

With these conventions (see ``tests/test_paper_equations.py``)

.. math::

    \delta e_a = f_u \frac{\sin\theta}{p - \cos\theta}, \qquad
    \delta e_d = -f_u \frac{\sin\theta}{1/p - \cos\theta},

so the paper's Eq. (4) and its F matrix of Section 3.2 hold as printed while its
Eq. (6) has ``alpha_a`` and ``alpha_d`` exchanged (the README's "Errata and readings").

Numeric and symbolic use
------------------------
Every function below accepts plain numbers *or* CasADi ``SX``/``MX`` expressions in
the pose fields (``PlanarPose(x, y, alpha)`` with symbolic fields), and returns numpy
values or CasADi expressions accordingly, from one implementation. Input checks and
the special values at infinity are applied on the numeric path only; the symbolic
path returns the raw rational expressions (for example ``rho = z / (fu x)``), which
are smooth wherever the numeric ones are finite.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .backend import CASADI_TYPES, array_lib, is_symbolic
from .errors import DegenerateGeometryError, EpioptError, finite_real

__all__ = [
    "Camera",
    "PlanarPose",
    "SymmetryMeasures",
    "baseline_angle",
    "baseline_angle_error",
    "baseline_in_camera",
    "camera_rotation",
    "check_principal_point",
    "circular_pose",
    "epipole_direction_deg",
    "epipole_displacements",
    "epipoles",
    "essential_matrix",
    "fundamental_matrix",
    "inverse_displacement",
    "inverse_displacements",
    "projection_matrix",
    "relative_configuration",
    "signed_area",
    "symmetry_measures",
    "wrap_angle",
]

#: Relative size below which a camera-frame baseline component is taken as exactly 0
#: on the numeric path (an epipole at infinity, or at the principal point).
ZERO_TOL = 1e-12

def _check_finite(name: str, value: Any) -> float:
    """A finite float (:func:`epiopt.errors.finite_real`); CasADi symbols pass through."""
    if isinstance(value, CASADI_TYPES):
        return value
    return finite_real(value, name)


def wrap_angle(angle):
    """Wrap an angle (radians) to the interval (-pi, pi]."""
    lib = array_lib(angle)
    if lib is ca:
        return ca.atan2(ca.sin(angle), ca.cos(angle))
    wrapped = np.arctan2(np.sin(angle), np.cos(angle))
    # arctan2 returns -pi for sin = -0.0; map it into (-pi, pi].
    return np.where(wrapped <= -np.pi, np.pi, wrapped) if np.ndim(wrapped) else (
        math.pi if wrapped <= -math.pi else float(wrapped)
    )


def check_principal_point(principal_point, image_size) -> tuple[float, float]:
    """A principal point of an image, checked to lie in it.

    A camera whose pixels mean something (a scene file's camera, photographs) has its
    principal point ``(u0, v0)`` in ``[0, width] x [0, height]``. (The normalised camera
    of the paper's simulations, ``u0 = v0 = 0``, is not checked: its image size has no
    pixel meaning, and the :class:`Camera` record itself accepts any finite point.)

    Parameters
    ----------
    principal_point : (float, float)
        ``(u0, v0)``, pixels.
    image_size : (int, int)
        ``(width, height)``, pixels.

    Returns
    -------
    (float, float)

    Raises
    ------
    EpioptError
        for a point that is not finite or lies outside the image.
    """
    u0 = _check_finite("u0", principal_point[0])
    v0 = _check_finite("v0", principal_point[1])
    w, h = image_size
    if not (0.0 <= u0 <= w and 0.0 <= v0 <= h):
        raise EpioptError(f"the principal point (u0, v0) = ({u0:g}, {v0:g}) px lies outside "
                          f"the {w}x{h} image: u0 must be in [0, {w}] and v0 in [0, {h}]")
    return u0, v0


@dataclass(frozen=True)
class Camera:
    """Pinhole intrinsics, Eq. (2).

    Parameters
    ----------
    fu, fv : float
        Focal lengths in pixels (``f kappa_u``, ``f kappa_v``); positive.
    u0, v0 : float
        Principal point, pixels; the only intrinsics the servoing law needs.
    width, height : int
        Image size in pixels.
    """

    fu: float
    fv: float
    u0: float
    v0: float
    width: int = 320
    height: int = 240

    def __post_init__(self) -> None:
        for name in ("fu", "fv", "u0", "v0"):
            v = _check_finite(f"Camera.{name}", getattr(self, name))
            object.__setattr__(self, name, v)
        if self.fu <= 0 or self.fv <= 0:
            raise EpioptError(
                f"focal lengths must be positive, got fu={self.fu}, fv={self.fv}"
            )
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or int(v) <= 0:
                raise EpioptError(f"Camera.{name} must be a positive integer, got {v!r}")
            object.__setattr__(self, name, int(v))

    @property
    def K(self) -> np.ndarray:
        """The 3x3 intrinsic matrix of Eq. (2)."""
        return np.array(
            [[self.fu, 0.0, self.u0], [0.0, self.fv, self.v0], [0.0, 0.0, 1.0]]
        )

    @property
    def principal_point(self) -> tuple[float, float]:
        """``(u0, v0)`` in pixels."""
        return (self.u0, self.v0)


@dataclass(frozen=True)
class PlanarPose:
    """A planar camera pose: centre ``(x, y, 0)`` in metres, heading ``alpha`` in radians.

    The fields may be CasADi symbols; the finiteness check applies to numbers only.
    """

    x: Any
    y: Any
    alpha: Any

    def __post_init__(self) -> None:
        for name in ("x", "y", "alpha"):
            object.__setattr__(
                self, name, _check_finite(f"PlanarPose.{name}", getattr(self, name))
            )

    @classmethod
    def from_degrees(cls, x: float, y: float, alpha_deg: float) -> PlanarPose:
        """A pose with the heading given in degrees."""
        return cls(x, y, math.radians(_check_finite("alpha_deg", alpha_deg)))

    @property
    def is_symbolic(self) -> bool:
        return is_symbolic(self.x, self.y, self.alpha)

    @property
    def alpha_deg(self) -> float:
        return math.degrees(self.alpha)

    @property
    def position(self):
        """Centre ``(x, y)`` in the world plane, metres."""
        if self.is_symbolic:
            return ca.vertcat(self.x, self.y)
        return np.array([self.x, self.y])

    def as_array(self) -> np.ndarray:
        """``[x, y, alpha]`` as a numpy array (numeric poses only)."""
        return np.array([self.x, self.y, self.alpha], dtype=float)


def camera_rotation(alpha) -> Any:
    """Camera-to-world rotation ``R_wc = [x_c, y_c, z_c]`` (columns) for heading alpha."""
    lib = array_lib(alpha)
    c, s = lib.cos(alpha), lib.sin(alpha)
    if lib is ca:
        return ca.vertcat(
            ca.horzcat(s, 0, c), ca.horzcat(-c, 0, s), ca.horzcat(0, -1, 0)
        )
    return np.array([[s, 0.0, c], [-c, 0.0, s], [0.0, -1.0, 0.0]])


def projection_matrix(camera: Camera, pose: PlanarPose) -> np.ndarray:
    """The 3x4 camera matrix ``P = K R_wc^T [I | -C]`` (world metres to pixels)."""
    R = camera_rotation(pose.alpha)
    C = np.array([pose.x, pose.y, 0.0])
    return camera.K @ R.T @ np.hstack([np.eye(3), -C[:, None]])


def _baseline_components(self_pose: PlanarPose, other_pose: PlanarPose):
    """``(x, z)``: the other centre minus this centre, in this camera's frame (metres).

    The y component is always 0 (both centres in the plane Z = 0).
    """
    lib = array_lib(self_pose.x, self_pose.y, self_pose.alpha,
               other_pose.x, other_pose.y, other_pose.alpha)
    dx = other_pose.x - self_pose.x
    dy = other_pose.y - self_pose.y
    c, s = lib.cos(self_pose.alpha), lib.sin(self_pose.alpha)
    return dx * s - dy * c, dx * c + dy * s


def baseline_in_camera(actual: PlanarPose, desired: PlanarPose):
    """Baseline components in each camera frame.

    Returns
    -------
    (xa, za), (xd, zd)
        ``(xa, za)``: the desired centre relative to the actual one, in the actual
        camera frame (image-right and optical-axis components, metres);
        ``(xd, zd)``: the actual centre relative to the desired one, in the desired
        camera frame.

    Raises
    ------
    DegenerateGeometryError
        (numeric path) if the camera centres coincide.
    """
    a = _baseline_components(actual, desired)
    d = _baseline_components(desired, actual)
    if not (actual.is_symbolic or desired.is_symbolic):
        if math.hypot(a[0], a[1]) == 0.0 or math.hypot(a[0], a[1]) < ZERO_TOL * max(
            1.0, abs(actual.x), abs(actual.y), abs(desired.x), abs(desired.y)
        ):
            raise DegenerateGeometryError(
                "the camera centres coincide (no baseline): the epipoles are undefined"
            )
        a = tuple(float(v) for v in _snap(*a))
        d = tuple(float(v) for v in _snap(*d))
    return a, d


def _snap(x: float, z: float) -> tuple[float, float]:
    """Set to 0 a component that is zero up to rounding (relative ZERO_TOL)."""
    n = math.hypot(x, z)
    return (0.0 if abs(x) < ZERO_TOL * n else x, 0.0 if abs(z) < ZERO_TOL * n else z)


def epipoles(camera: Camera, actual: PlanarPose, desired: PlanarPose):
    """Homogeneous epipoles ``(e_a, e_d)`` in pixels, Eq. (7).

    Numeric path: a finite epipole is returned as ``(u, v0, 1)``; an epipole at
    infinity (the other centre in this camera's image plane) as ``(+-1, 0, 0)``.
    Symbolic path: the unnormalised vector ``(fu x + u0 z, v0 z, z)``.
    """
    out = []
    for x, z in baseline_in_camera(actual, desired):
        if is_symbolic(x, z):
            out.append(ca.vertcat(camera.fu * x + camera.u0 * z, camera.v0 * z, z))
        elif z == 0.0:
            out.append(np.array([math.copysign(1.0, x), 0.0, 0.0]))
        else:
            out.append(np.array([camera.fu * x / z + camera.u0, camera.v0, 1.0]))
    return tuple(out)


def epipole_displacements(camera: Camera, actual: PlanarPose, desired: PlanarPose):
    """Epipole displacements ``(de_a, de_d)`` of Eq. (8), pixels.

    ``de = fu x / z``; ``+-inf`` (sign of ``x``) for an epipole at infinity on the
    numeric path.
    """
    out = []
    for x, z in baseline_in_camera(actual, desired):
        if is_symbolic(x, z):
            out.append(camera.fu * x / z)
        elif z == 0.0:
            out.append(math.copysign(math.inf, x))
        else:
            out.append(camera.fu * x / z)
    return tuple(out)


def inverse_displacement(x, z, fu, *, regularisation=0.0, u0_error=0.0):
    """Inverse epipole displacement ``rho = 1/de = z / (fu x)`` of one camera, 1/pixel (Eq. (8)).

    The one home of this formula: the geometry, the ideal measurements of the closed
    loops and the stability maps call it.

    Parameters
    ----------
    x, z : float or casadi.SX/MX
        Baseline components in this camera's frame (:func:`baseline_in_camera`): ``x``
        along image right, ``z`` along the optical axis (any common length unit).
    fu : float or casadi.SX/MX
        Horizontal focal length, pixels.
    regularisation : float
        A length ``eps`` > 0 gives ``z x / (fu (x^2 + eps^2))``: equal to ``z / (fu x)``
        for ``|x| >> eps`` and defined (zero) on a path through ``x = z = 0`` (the goal
        itself); for symbolic inputs only (the continuous loop's ODE).
    u0_error : float
        Error of the principal point the observer assumes, pixels: the measured
        displacement is ``de - u0_error``, so ``rho = z / (fu x - u0_error z)``.

    Returns
    -------
    float or casadi expression
        0 for an epipole at infinity (``z = 0``). The numeric path returns ``+-inf``
        (sign of ``z``) for an epipole at the principal point (zero denominator).
    """
    if is_symbolic(x, z, fu):
        if regularisation:
            return z * x / (fu * (x * x + regularisation * regularisation))
        if u0_error:
            return z / (fu * x - u0_error * z)
        return z / (fu * x)
    den = fu * x - u0_error * z if u0_error else fu * x
    if den == 0.0:
        return math.copysign(math.inf, z)
    return z / den


def inverse_displacements(camera: Camera, actual: PlanarPose, desired: PlanarPose):
    """Inverse epipole displacements ``(rho_a, rho_d) = (1/de_a, 1/de_d)``, 1/pixel.

    ``rho = z / (fu x)`` (:func:`inverse_displacement`) is 0 for an epipole at infinity
    (the goal of the circular phase), which is why the estimators and controllers use
    it. It is infinite only when the other centre lies on this camera's optical axis
    (epipole at the principal point): the numeric path then returns ``+-inf`` with the
    sign of ``z``.
    """
    return tuple(inverse_displacement(x, z, camera.fu)
                 for x, z in baseline_in_camera(actual, desired))


def symmetry_measures(rho_a, rho_d):
    """The symmetry measures ``(m_a, m_s)`` of Sections 5 and 5.2, 1/pixel.

    ``m_a = 1/de_a + 1/de_d = rho_a + rho_d`` (asymmetry, zero iff ``p = 1``) and
    ``m_s = 1/de_a - 1/de_d = rho_a - rho_d`` (zero at the goal).

    Raises
    ------
    DegenerateGeometryError
        (numeric path) if a measure is undefined: both inverse displacements infinite
        (the aligned case of Section 5, where ``m_a -> infinity``) or not a number.
    """
    if is_symbolic(rho_a, rho_d):
        return rho_a + rho_d, rho_a - rho_d
    ra, rd = np.asarray(rho_a, dtype=float), np.asarray(rho_d, dtype=float)
    if np.any(np.isnan(ra)) or np.any(np.isnan(rd)):
        raise DegenerateGeometryError("an inverse epipole displacement is NaN")
    if np.any(np.isinf(ra) & np.isinf(rd)):
        raise DegenerateGeometryError(
            "both epipoles are at the principal point (aligned cameras, Section 5): "
            "m_a and m_s are undefined"
        )
    m_a, m_s = ra + rd, ra - rd
    if m_a.ndim == 0:
        return float(m_a), float(m_s)
    return m_a, m_s


class SymmetryMeasures:
    """Mixin of a record with ``rho_a`` and ``rho_d`` (1/pixel): its ``m_a`` and ``m_s``.

    The measures of :func:`symmetry_measures` as properties, for measurements and
    estimates; unlike that function they do not refuse undefined values: a failed
    record (``rho`` NaN) has NaN measures.
    """

    __slots__ = ()

    @property
    def m_a(self) -> float:
        """Asymmetry measure ``m_a = rho_a + rho_d`` (Section 5), 1/pixel."""
        return self.rho_a + self.rho_d

    @property
    def m_s(self) -> float:
        """Symmetry measure ``m_s = rho_a - rho_d`` (Section 5.2), 1/pixel."""
        return self.rho_a - self.rho_d


def _skew(t):
    if is_symbolic(t):
        return ca.skew(t)
    return np.array([[0.0, -t[2], t[1]], [t[2], 0.0, -t[0]], [-t[1], t[0], 0.0]])


def essential_matrix(actual: PlanarPose, desired: PlanarPose):
    """Essential matrix ``E = [t]x R`` with ``x_d^T E x_a = 0`` (normalised coordinates).

    ``R = R_d^T R_a`` and ``t = R_d^T (C_a - C_d)`` map actual-camera coordinates to
    desired-camera coordinates: ``X_d = R X_a + t``. Metres (E scales with the
    baseline).
    """
    sym = actual.is_symbolic or desired.is_symbolic
    Ra, Rd = camera_rotation(actual.alpha), camera_rotation(desired.alpha)
    if sym:
        dC = ca.vertcat(actual.x - desired.x, actual.y - desired.y, 0)
        R = ca.mtimes(Rd.T, Ra)
        t = ca.mtimes(Rd.T, dC)
        return ca.mtimes(ca.skew(t), R)
    if actual.x == desired.x and actual.y == desired.y:
        raise DegenerateGeometryError("the camera centres coincide (no baseline)")
    dC = np.array([actual.x - desired.x, actual.y - desired.y, 0.0])
    return _skew(Rd.T @ dC) @ (Rd.T @ Ra)


def fundamental_matrix(camera: Camera, actual: PlanarPose, desired: PlanarPose):
    """Fundamental matrix ``F = K^-T E K^-1`` with ``x_d^T F x_a = 0`` (pixels)."""
    E = essential_matrix(actual, desired)
    Kinv = np.linalg.inv(camera.K)
    if is_symbolic(E):
        return ca.mtimes([Kinv.T, E, Kinv])
    return Kinv.T @ E @ Kinv


def circular_pose(phi: float, radius: float = 1.0, centre=(0.0, 0.0)) -> PlanarPose:
    """The pose on a circle about ``centre`` at polar angle ``phi``, looking at the centre.

    This is the parametrisation of the paper's Eq. (14) (Fig. 9):
    ``X = r cos phi``, ``Y = r sin phi``, ``alpha = phi + pi``.
    """
    lib = array_lib(phi, radius)
    return PlanarPose(
        centre[0] + radius * lib.cos(phi),
        centre[1] + radius * lib.sin(phi),
        phi + math.pi,
    )


def relative_configuration(actual: PlanarPose, desired: PlanarPose) -> dict:
    """The relative configuration ``(theta, p)`` of Section 3.2 (numeric poses).

    Returns a dict with ``theta`` (rad, ``alpha_d - alpha_a`` wrapped to (-pi, pi]),
    ``o`` (the intersection of the optical axes, metres), ``r_act``, ``r_des``
    (signed distances from the centres to ``o``, positive
    when ``o`` is in front of the camera) and ``p = r_act / r_des``.

    Raises
    ------
    DegenerateGeometryError
        if the centres coincide, the optical axes are parallel, or ``o`` is at the
        desired centre (``r_des = 0``).
    """
    baseline_in_camera(actual, desired)  # raises for coincident centres
    theta = wrap_angle(desired.alpha - actual.alpha)
    za = np.array([math.cos(actual.alpha), math.sin(actual.alpha)])
    zd = np.array([math.cos(desired.alpha), math.sin(desired.alpha)])
    A = np.column_stack([za, -zd])
    b = desired.position - actual.position
    if abs(np.linalg.det(A)) < 1e-12:
        raise DegenerateGeometryError(
            "the optical axes are parallel: they do not meet, so (theta, p) of "
            "Section 3.2 are undefined (the epipoles themselves are still defined)"
        )
    r_act, r_des = np.linalg.solve(A, b)
    if r_des == 0.0:
        raise DegenerateGeometryError("the optical axes meet at the desired centre")
    o = actual.position + r_act * za
    return {"theta": float(theta), "o": o, "r_act": float(r_act),
            "r_des": float(r_des), "p": float(r_act / r_des)}


def epipole_direction_deg(rho, fu: float):
    """Direction ``psi`` of the epipole ``(1, 0, rho)`` on the horizon, degrees in [0, 180].

    The one angle chart of the package: ``psi = atan2(1, fu rho)``, the angle of the
    camera-frame direction ``(fu rho, 1)`` from image right. An epipole at infinity
    (``rho = 0``) has ``psi = 90``; at the principal point (``rho = +-inf``) 0 or 180,
    which are the same line. ``fu`` may be any positive scale (pixels; the estimators use
    their own length scale). Vectorised over ``rho``.
    """
    return np.degrees(np.arctan2(1.0, fu * np.asarray(rho, dtype=float)))


def baseline_angle(rho, fu: float):
    """The direction of the baseline line implied by an inverse displacement, degrees.

    The epipole ``(1, 0, rho)`` (centred homogeneous pixels) is the camera-frame
    direction ``(1, 0, fu rho)``: its angle from the image-right axis towards the
    optical axis is ``atan(fu rho) = 90 - psi`` (:func:`epipole_direction_deg`), in
    (-90, 90] (a line: the epipole does not tell the sign of the baseline). ``rho = 0``
    (epipole at infinity) gives 0 and ``rho = +-inf`` (epipole at the principal point)
    gives 90. Vectorised over ``rho``.
    """
    r = np.asarray(rho, dtype=float)
    out = np.degrees(np.arctan(fu * r))
    out = np.where(out <= -90.0, 90.0, out)
    return float(out) if out.ndim == 0 else out


def baseline_angle_error(rho_est, rho_true, fu: float):
    """Angle between an estimated and the true baseline line in one camera, degrees.

    In [0, 90]; meaningful when an epipole is far outside the image (``rho -> 0``),
    unlike a distance in pixels. NaN where an input is NaN (a missing estimate).
    """
    d = np.asarray(baseline_angle(rho_est, fu)) - np.asarray(baseline_angle(rho_true, fu))
    err = np.abs((d + 90.0) % 180.0 - 90.0)
    return float(err) if np.ndim(err) == 0 else err


def signed_area(points: np.ndarray) -> float:
    """Signed area of a closed polygon by the shoelace formula, pixels^2.

    ``points`` is ``(n, 2)`` ``(u, v)``; the area is positive when the polygon turns
    from the u axis towards the v axis (clockwise on screen, where v points down).
    """
    u, v = points[:, 0], points[:, 1]
    return 0.5 * float(np.dot(u, np.roll(v, -1)) - np.dot(v, np.roll(u, -1)))
