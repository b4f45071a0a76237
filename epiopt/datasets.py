r"""Real photographs: the Middlebury "dinoSparseRing" set, rectified to upright cameras.

The data set (Seitz, Curless, Diebel, Scharstein, Szeliski, CVPR 2006; the Middlebury
multi-view stereo benchmark) has 16 calibrated 640 x 480 photographs of a white,
untextured dinosaur on black, taken from camera centres on one circle (a "ring").
Its calibration file ``dinoSR_par.txt`` gives ``K``, ``R``, ``t`` per image with
``x ~ K [R | t] X`` (world metres to pixels, pixel centres at integers, origin
top-left): ``R`` maps world to camera coordinates, the centre is ``C = -R^T t`` and
the optical axis in the world is the third row of ``R``. (The printed rotations are
orthonormal to ~1.5e-6 only; the code uses ``R^-1`` for ``R^T`` so that every relation
below holds to rounding, a difference of ~1e-6 m in the centres.) The images are not part of
the package: :func:`load_middlebury_ring` finds them at a path given by the user,
else at ``$EPIOPT_MIDDLEBURY``, else in the folder ``shared/data/middlebury-dinoSparseRing``
beside the source checkout, in the folder that holds it (:func:`default_data_path`).

Ring-plane world frame
----------------------
The camera centres lie on one plane (residual ~1e-13 m) and on one circle
(:func:`fit_ring`). The ring frame has its origin at the circle centre, ``Z`` along
the plane normal pointing *up* (away from the side the cameras look to: the object
lies 0.167 m below the ring plane), ``X`` towards the centre of the first view and
``Y = Z x X``. In this frame every centre has ``Z = 0``: it is the world frame of
:mod:`epiopt.geometry`.

Virtual upright cameras
-----------------------
The real cameras look 15.85 deg down and their images are turned by about 90 deg.
View ``i`` is re-imaged by a camera with the same centre whose optical axis is the
real optical axis projected into the ring plane (heading ``alpha_i``), whose image
"down" axis is minus the plane normal, and whose intrinsics ``K_v``
(:attr:`RingDataset.camera`, the same for every view) are chosen once for the set.
Its world-to-camera rotation is ``R_v = (B R_wc(alpha_i))^T``, with ``B`` the ring
frame's axes (columns, original world coordinates) and ``R_wc`` of
:func:`epiopt.geometry.camera_rotation`; so the virtual camera is exactly the
upright camera of :class:`epiopt.PlanarPose` ``(x_i, y_i, alpha_i)``. A pure rotation
about the centre maps real to virtual pixels by the homography

.. math::

    x_v \sim H_i x, \qquad H_i = K_v R_{v,i} R_i^{-1} K^{-1},

and after it the epipoles of every pair lie on the horizon ``v = v0`` (Eq. (7)).

Silhouettes
-----------
:func:`rectified_silhouette_contour` segments the object in the *real* image and
maps the contour points with ``H_i`` (exact; warping the image first would resample
and blur it). The segmentation follows the data set's recipe (grey value above
0.19), with two changes that matter for epipolar tangents: a morphological
*closing* (dilate and erode by the same radius, 10 px, filling shadows and the
gaps between the spines) instead of the README's dilate 10 px / erode 7 px, which
grows the silhouette by 3 px to make a conservative visual hull and would push every
tangent outwards; and sub-pixel boundaries, by thresholding the grey image
bilinearly upsampled by 4. The contour is the outer boundary of the largest
component. The silhouettes of views 2 and 3 (file numbers) touch the image
border, so their contours are cut and their tangents may be wrong: such a contour is
flagged (:attr:`SilhouetteContour.touches_border`) and refused unless
``allow_cut=True``. View 6 is not in the authors' list of good silhouettes
(``dinoSR_good_silhouette_images.txt``, :attr:`RingView.good_silhouette`).

Indices
-------
Functions take 0-based view indices ``i`` (``dataset.views[i]``); the file names
count from 1 (``dinoSR0001.png`` is view 0), :attr:`RingView.number` is that number.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from itertools import permutations
from pathlib import Path

import cv2
import numpy as np
from scipy.optimize import least_squares

from .errors import ContourError, DegenerateGeometryError, EpioptError
from .geometry import (
    Camera,
    PlanarPose,
    baseline_angle,
    baseline_angle_error,
    camera_rotation,
    inverse_displacements,
    signed_area,
    wrap_angle,
)
from .tangents import tangent_parameters

__all__ = [
    "DATA_ENV",
    "OBJECT_BOX",
    "RingDataset",
    "RingGeometry",
    "RingView",
    "SilhouetteContour",
    "TrueEpipoles",
    "baseline_angle",
    "baseline_angle_error",
    "default_data_path",
    "find_middlebury_ring",
    "fit_ring",
    "label_consistency",
    "load_middlebury_ring",
    "rectified_silhouette_contour",
    "rectified_view",
    "rotation_sign",
    "silhouette_contour",
    "true_epipoles",
    "usable_views",
    "view_image",
    "virtual_geometry_error",
]

#: Environment variable naming the folder of the dinoSparseRing data.
DATA_ENV = "EPIOPT_MIDDLEBURY"
#: The calibration file and the list of good silhouettes, inside the data folder.
PAR_FILE = "dinoSR_par.txt"
GOOD_FILE = "dinoSR_good_silhouette_images.txt"
#: Tight bounding box of the dinosaur (world metres, corners), from the data's README.
OBJECT_BOX = np.array([[-0.061897, -0.018874, -0.057845], [0.010897, 0.068227, 0.015495]])
#: Largest |R R^T - I| accepted for a calibration rotation.
ROTATION_TOL = 1e-4
#: Default focal length of the virtual cameras, pixels (the real one is 3310 px).
DEFAULT_FOCAL = 900.0


def default_data_path() -> Path:
    """``shared/data/middlebury-dinoSparseRing`` in the folder that holds the source checkout."""
    import epiopt

    return Path(epiopt.__file__).resolve().parents[1].parent / "shared" / "data" / (
        "middlebury-dinoSparseRing"
    )


def find_middlebury_ring(path: str | os.PathLike | None = None) -> Path:
    """The data folder: ``path``, else ``$EPIOPT_MIDDLEBURY``, else the default.

    Raises
    ------
    EpioptError
        if that folder does not exist or has no ``dinoSR_par.txt``, naming where it
        looked and how to point at the data.
    """
    if path is not None:
        folder, how = Path(path), "given path"
    elif os.environ.get(DATA_ENV):
        folder, how = Path(os.environ[DATA_ENV]), f"${DATA_ENV}"
    else:
        folder, how = default_data_path(), "default location"
    hint = (f"pass the folder of the Middlebury dinoSparseRing data (with {PAR_FILE} and "
            f"dinoSR0001.png ... dinoSR0016.png) or set ${DATA_ENV}")
    if not folder.is_dir():
        raise EpioptError(f"dinoSparseRing data folder not found ({how}): {folder}; {hint}")
    if not (folder / PAR_FILE).is_file():
        raise EpioptError(f"no {PAR_FILE} in the data folder ({how}) {folder}; {hint}")
    return folder


@dataclass(frozen=True, eq=False)
class RingView:
    """One calibrated photograph: ``x ~ K [R | t] X``.

    Attributes
    ----------
    index : int
        0-based position in the calibration file.
    name : str
        Image file name (``dinoSR0001.png``); :attr:`number` is its 1-based number.
    path : Path
        The image file.
    K : (3, 3) ndarray
        Intrinsics, pixels.
    R : (3, 3) ndarray
        World-to-camera rotation.
    t : (3,) ndarray
        Translation, metres (camera frame).
    good_silhouette : bool
        Whether the authors list the image as giving a good silhouette.
    """

    index: int
    name: str
    path: Path
    K: np.ndarray
    R: np.ndarray
    t: np.ndarray
    good_silhouette: bool

    @property
    def number(self) -> int:
        """The 1-based view number of the file name (``dinoSR0007.png`` -> 7)."""
        return self.index + 1

    @property
    def centre(self) -> np.ndarray:
        """Camera centre ``C = -R^-1 t`` (the null vector of ``P``), world metres."""
        return -np.linalg.solve(self.R, self.t)

    @property
    def optical_axis(self) -> np.ndarray:
        """Unit optical axis in the world, ``R^-1 e_3`` normalised (~ third row of R)."""
        z = np.linalg.solve(self.R, np.array([0.0, 0.0, 1.0]))
        return z / np.linalg.norm(z)

    @property
    def projection_matrix(self) -> np.ndarray:
        """``P = K [R | t]`` (3 x 4)."""
        return self.K @ np.hstack([self.R, self.t[:, None]])


@dataclass(frozen=True, eq=False)
class RingGeometry:
    """The plane and circle of the camera centres (world metres).

    Attributes
    ----------
    origin : (3,) ndarray
        Circle centre (in the plane).
    normal : (3,) ndarray
        Unit plane normal pointing up, away from the side the cameras look to.
    x_axis, y_axis : (3,) ndarray
        In-plane unit axes of the ring frame, ``x_axis`` towards the first centre,
        ``y_axis = normal x x_axis``.
    radius : float
        Circle radius.
    plane_residual : float
        Largest distance of a centre from the plane.
    circle_residual : float
        RMS in-plane distance of the centres from the circle.
    """

    origin: np.ndarray
    normal: np.ndarray
    x_axis: np.ndarray
    y_axis: np.ndarray
    radius: float
    plane_residual: float
    circle_residual: float

    @property
    def basis(self) -> np.ndarray:
        """``B = [x_axis, y_axis, normal]`` (columns): ring-frame to world rotation."""
        return np.column_stack([self.x_axis, self.y_axis, self.normal])

    def to_ring(self, points) -> np.ndarray:
        """World points (..., 3) in ring-frame coordinates (..., 3), metres."""
        return (np.asarray(points, dtype=float) - self.origin) @ self.basis


def fit_ring(centres, optical_axes) -> RingGeometry:
    """Fit the plane and the circle of camera centres.

    The plane is the total-least-squares plane (SVD of the centred points); its
    normal is oriented against the mean optical axis (the cameras look down at the
    object). The circle is the geometric least-squares circle in the plane
    (``scipy.optimize.least_squares`` from the algebraic Kasa fit).

    Parameters
    ----------
    centres : (n, 3) array_like
        Camera centres, world metres, ``n >= 3``.
    optical_axes : (n, 3) array_like
        Unit optical axes in the world.

    Raises
    ------
    DegenerateGeometryError
        for fewer than three centres, collinear centres, or optical axes in the plane
        on average (no "down").
    """
    C = np.asarray(centres, dtype=float)
    Z = np.asarray(optical_axes, dtype=float)
    if C.ndim != 2 or C.shape[1] != 3 or len(C) < 3 or Z.shape != C.shape:
        raise DegenerateGeometryError(
            f"a ring needs at least 3 centres and as many optical axes, got {C.shape} "
            f"and {Z.shape}")
    mean = C.mean(axis=0)
    _, sv, vt = np.linalg.svd(C - mean)
    if sv[1] <= 1e-9 * max(sv[0], 1e-300):
        raise DegenerateGeometryError("the camera centres are collinear: no ring plane")
    normal = vt[2]
    down = float(Z.mean(axis=0) @ normal)
    if abs(down) < 1e-9:
        raise DegenerateGeometryError(
            "the optical axes lie in the ring plane on average: 'up' is undefined")
    if down > 0:
        normal = -normal
    offsets = (C - mean) @ normal
    # Temporary in-plane axes for the 2-D circle fit.
    e1 = vt[0]
    e2 = np.cross(normal, e1)
    xy = np.column_stack([(C - mean) @ e1, (C - mean) @ e2])
    A = np.column_stack([2 * xy, np.ones(len(xy))])
    sol = np.linalg.lstsq(A, (xy**2).sum(axis=1), rcond=None)[0]  # Kasa fit
    c0 = sol[:2]
    r0 = math.sqrt(max(sol[2] + c0 @ c0, 0.0))

    def resid(p):
        return np.hypot(xy[:, 0] - p[0], xy[:, 1] - p[1]) - p[2]

    fit = least_squares(resid, np.array([c0[0], c0[1], r0]), method="lm", xtol=1e-15,
                        ftol=1e-15, gtol=1e-15)
    cx, cy, r = fit.x
    origin = mean + cx * e1 + cy * e2
    x_axis = C[0] - origin
    x_axis = x_axis - (x_axis @ normal) * normal
    if np.linalg.norm(x_axis) < 1e-12:
        raise DegenerateGeometryError("the first camera centre is at the circle centre")
    x_axis /= np.linalg.norm(x_axis)
    y_axis = np.cross(normal, x_axis)
    return RingGeometry(origin=origin, normal=normal, x_axis=x_axis, y_axis=y_axis,
                        radius=float(abs(r)), plane_residual=float(np.max(np.abs(offsets))),
                        circle_residual=float(np.sqrt(np.mean(fit.fun**2))))


@dataclass(frozen=True, eq=False)
class RingDataset:
    """The dinoSparseRing photographs with their virtual upright cameras.

    Attributes
    ----------
    path : Path
        The data folder.
    views : tuple of RingView
        The calibrated photographs, in file order.
    ring : RingGeometry
        Plane and circle of the centres; its frame is the world frame of the poses.
    camera : Camera
        Intrinsics ``K_v`` and image size of the virtual cameras (every view).
    poses : tuple of PlanarPose
        Planar pose ``(x, y, alpha)`` of each virtual camera in the ring frame.
    rotations : tuple of (3, 3) ndarray
        World-to-camera rotation ``R_v`` of each virtual camera (original world).
    homographies : tuple of (3, 3) ndarray
        ``H_i = K_v R_v R^-1 K^-1``: real pixels to virtual pixels.
    image_size : (int, int)
        ``(width, height)`` of the real photographs.
    """

    path: Path
    views: tuple[RingView, ...]
    ring: RingGeometry
    camera: Camera
    poses: tuple[PlanarPose, ...]
    rotations: tuple[np.ndarray, ...]
    homographies: tuple[np.ndarray, ...]
    image_size: tuple[int, int] = field(default=(640, 480))

    def __len__(self) -> int:
        return len(self.views)

    def view(self, i: int) -> RingView:
        """``views[i]`` with a clear error for a bad index."""
        return self.views[_check_index(self, i)]

    def virtual_projection_matrix(self, i: int) -> np.ndarray:
        """``P_v = K_v R_v [I | -C]`` of virtual camera ``i`` (world metres to pixels)."""
        v = self.view(i)
        return self.camera.K @ self.rotations[i] @ np.hstack([np.eye(3), -v.centre[:, None]])


def _check_index(dataset: RingDataset, i) -> int:
    if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
        raise EpioptError(f"a view index must be an integer, got {i!r}")
    if not 0 <= int(i) < len(dataset.views):
        raise EpioptError(
            f"view index {i} out of range: the data set has views 0..{len(dataset.views) - 1}"
            " (0-based; the file dinoSR0001.png is view 0)")
    return int(i)


def _parse_par(path: Path) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]:
    """Rows ``(name, K, R, t)`` of a Middlebury ``*_par.txt`` file."""
    try:
        lines = [ln.strip() for ln in path.read_text(encoding="utf-8").splitlines()]
    except (OSError, UnicodeDecodeError) as exc:
        raise EpioptError(f"cannot read {path}: {exc}") from exc
    lines = [ln for ln in lines if ln]
    if not lines:
        raise EpioptError(f"{path} is empty")
    try:
        n = int(lines[0])
    except ValueError as exc:
        raise EpioptError(
            f"{path}, line 1: expected the number of images, got {lines[0]!r}") from exc
    if n < 3 or len(lines) - 1 != n:
        raise EpioptError(
            f"{path}: line 1 announces {n} images but {len(lines) - 1} lines follow "
            "(at least 3 needed)")
    rows = []
    for k, line in enumerate(lines[1:], start=2):
        tok = line.split()
        if len(tok) != 22:
            raise EpioptError(
                f"{path}, line {k}: expected 'imgname k11..k33 r11..r33 t1 t2 t3' "
                f"(22 fields), got {len(tok)}")
        try:
            v = np.array([float(x) for x in tok[1:]])
        except ValueError as exc:
            raise EpioptError(f"{path}, line {k}: non-numeric calibration value") from exc
        if not np.all(np.isfinite(v)):
            raise EpioptError(f"{path}, line {k}: non-finite calibration value")
        K, R, t = v[:9].reshape(3, 3), v[9:18].reshape(3, 3), v[18:21]
        if abs(K[2, 2]) < 1e-12 or np.any(np.abs(K[2, :2]) > 1e-12) or K[1, 0] != 0:
            raise EpioptError(f"{path}, line {k}: K is not an upper-triangular intrinsic "
                              "matrix")
        K = K / K[2, 2]
        if K[0, 0] <= 0 or K[1, 1] <= 0:
            raise EpioptError(f"{path}, line {k}: K has non-positive focal lengths")
        # The file's rotations are orthonormal to ~1.5e-6 (printed digits); they are
        # used as given, with R^-1 where the README's R^T is meant (C = -R^-1 t differs
        # from -R^T t by ~1e-6 m), so that H P = P_v holds exactly.
        if np.max(np.abs(R @ R.T - np.eye(3))) > ROTATION_TOL or np.linalg.det(R) < 0:
            raise EpioptError(f"{path}, line {k}: R is not a rotation matrix "
                              f"(|R R^T - I| > {ROTATION_TOL:g} or det R < 0)")
        rows.append((tok[0], K, R, t))
    names = [r[0] for r in rows]
    if len(set(names)) != len(names):
        raise EpioptError(f"{path}: repeated image names")
    return rows


def _virtual_rotation(ring: RingGeometry, axis: np.ndarray) -> tuple[np.ndarray, float]:
    """``(R_v, alpha)``: the upright camera whose axis is ``axis`` projected in the plane."""
    z = axis - (axis @ ring.normal) * ring.normal
    if np.linalg.norm(z) < 1e-9:
        raise DegenerateGeometryError("an optical axis is perpendicular to the ring plane")
    alpha = math.atan2(float(z @ ring.y_axis), float(z @ ring.x_axis))
    R_v = (ring.basis @ camera_rotation(alpha)).T  # world -> virtual camera
    return R_v, alpha


def _virtual_camera(Ks, rotations_real, rotations_v, image_size, focal, margin,
                    include_horizon) -> Camera:
    """``K_v`` and a size that holds every real image frame (and the horizon)."""
    w, h = image_size
    corners = np.array([[-0.5, -0.5, 1], [w - 0.5, -0.5, 1], [w - 0.5, h - 0.5, 1],
                        [-0.5, h - 0.5, 1]], dtype=float).T
    K0 = np.diag([focal, focal, 1.0])
    pts = []
    for K, R, Rv in zip(Ks, rotations_real, rotations_v):
        q = K0 @ Rv @ np.linalg.solve(K @ R, corners)
        if np.any(q[2] <= 0):
            raise DegenerateGeometryError(
                "a real image corner maps behind a virtual camera: the real camera is "
                "tilted too far from the ring plane for an upright virtual view")
        pts.append(q[:2] / q[2])
    pts = np.hstack(pts)
    umin, vmin = pts.min(axis=1)
    umax, vmax = pts.max(axis=1)
    if include_horizon:
        vmin, vmax = min(vmin, 0.0), max(vmax, 0.0)
    u0 = math.ceil(margin - umin)
    v0 = math.ceil(margin - vmin)
    width = int(math.ceil(u0 + umax + margin))
    height = int(math.ceil(v0 + vmax + margin))
    return Camera(fu=focal, fv=focal, u0=float(u0), v0=float(v0), width=width,
                  height=height)


def load_middlebury_ring(path: str | os.PathLike | None = None, *,
                         focal: float = DEFAULT_FOCAL, margin: float = 8.0,
                         include_horizon: bool = True) -> RingDataset:
    """Load the dinoSparseRing calibration and build the virtual upright cameras.

    Parameters
    ----------
    path : path-like, optional
        The data folder; default ``$EPIOPT_MIDDLEBURY`` or :func:`default_data_path`.
    focal : float
        Focal length ``fu = fv`` of the virtual cameras, pixels (default 900; the
        real 3310 px keeps the photographs' resolution in the rectified images).
    margin : float
        Border, pixels, around the union of the warped real image frames that sets
        the virtual image size and principal point (every real pixel of every view
        lands inside the virtual image).
    include_horizon : bool
        Also make the horizon row ``v = v0`` part of the virtual image (the epipoles
        lie on it; the object is about 15 deg below it).

    Raises
    ------
    EpioptError
        if the folder, the calibration file, the list of good silhouettes or an
        image file is missing, or the calibration is malformed.
    """
    folder = find_middlebury_ring(path)
    focal = float(focal)
    if not math.isfinite(focal) or focal <= 0:
        raise EpioptError(f"focal must be a positive number of pixels, got {focal}")
    rows = _parse_par(folder / PAR_FILE)
    good_path = folder / GOOD_FILE
    if not good_path.is_file():
        raise EpioptError(f"missing {GOOD_FILE} in the data folder {folder}")
    good = {ln.strip() for ln in good_path.read_text(encoding="utf-8").splitlines()
            if ln.strip()}
    unknown = good - {r[0] for r in rows}
    if unknown:
        raise EpioptError(f"{good_path} names images that {PAR_FILE} does not: "
                          f"{', '.join(sorted(unknown))}")
    views = []
    for k, (name, K, R, t) in enumerate(rows):
        img = folder / name
        if not img.is_file():
            raise EpioptError(f"image {name} listed in {PAR_FILE} is missing from {folder}")
        views.append(RingView(index=k, name=name, path=img, K=K, R=R, t=t,
                              good_silhouette=name in good))
    image_size = _image_size(views[0].path)
    ring = fit_ring([v.centre for v in views], [v.optical_axis for v in views])
    rv = [_virtual_rotation(ring, v.optical_axis) for v in views]
    rotations = tuple(r for r, _ in rv)
    camera = _virtual_camera([v.K for v in views], [v.R for v in views], rotations,
                             image_size, focal, margin, include_horizon)
    poses = []
    for v, (_, alpha) in zip(views, rv):
        x, y, _ = ring.to_ring(v.centre)
        poses.append(PlanarPose(float(x), float(y), alpha))
    homographies = tuple(camera.K @ Rv @ np.linalg.inv(v.K @ v.R)  # K_v R_v R^-1 K^-1
                         for v, Rv in zip(views, rotations))
    return RingDataset(path=folder, views=tuple(views), ring=ring, camera=camera,
                       poses=tuple(poses), rotations=rotations, homographies=homographies,
                       image_size=image_size)


def _image_size(path: Path) -> tuple[int, int]:
    img = _read_grey(path)
    return (img.shape[1], img.shape[0])


def _read_grey(path: Path) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise EpioptError(f"cannot read the image {path} (missing or not an image file)")
    return img


def view_image(dataset: RingDataset, i: int) -> np.ndarray:
    """The real photograph ``i`` as a grey float image in [0, 1] (H x W, float64).

    Grey is OpenCV's luma ``0.299 R + 0.587 G + 0.114 B``.
    """
    v = dataset.view(i)
    img = _read_grey(v.path)
    if (img.shape[1], img.shape[0]) != tuple(dataset.image_size):
        raise EpioptError(f"{v.name} is {img.shape[1]}x{img.shape[0]}, expected "
                          f"{dataset.image_size[0]}x{dataset.image_size[1]}")
    return img.astype(np.float64) / 255.0


def rectified_view(dataset: RingDataset, i: int) -> np.ndarray:
    """Photograph ``i`` seen by its virtual upright camera (grey float64 in [0, 1]).

    The real grey image warped by ``H_i`` (``cv2.warpPerspective``, bilinear, black
    outside the real frame), ``camera.height x camera.width``.
    """
    img = view_image(dataset, i)
    cam = dataset.camera
    return cv2.warpPerspective(img, dataset.homographies[i], (cam.width, cam.height),
                               flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                               borderValue=0.0)


@dataclass(frozen=True, eq=False)
class SilhouetteContour:
    """The outer silhouette contour of one view.

    Attributes
    ----------
    points : (M, 2) ndarray
        Closed contour in the *virtual* image, pixels ``(u, v)``, first point not
        repeated, counter-ordered so that its shoelace area is positive.
    real_points : (M, 2) ndarray
        The same points in the real photograph, pixels.
    touches_border : bool
        The silhouette touches the real image border (the contour is cut there).
    area : float
        Area enclosed by ``points``, virtual pixels squared.
    threshold : float
        Grey threshold used, [0, 1].
    """

    points: np.ndarray
    real_points: np.ndarray
    touches_border: bool
    area: float
    threshold: float


def _apply_homography(H: np.ndarray, p: np.ndarray) -> np.ndarray:
    q = np.column_stack([p, np.ones(len(p))]) @ H.T
    if np.any(q[:, 2] <= 0):
        raise ContourError("a contour point maps behind the virtual camera")
    return q[:, :2] / q[:, 2:]


def silhouette_contour(grey: np.ndarray, threshold: float = 0.19, *,
                       close_radius: int = 10, upsample: int = 4,
                       ) -> tuple[np.ndarray, bool]:
    """Outer contour of the largest bright object in a grey image.

    Steps: threshold (``grey > threshold``), morphological closing with a disk of
    ``close_radius`` pixels, largest connected component with its holes filled; then,
    for sub-pixel accuracy, the grey image is upsampled ``upsample`` times
    (bilinear), thresholded again near that component and united with the component
    shrunk by one pixel (which keeps the bridges of the closing), and the outer
    boundary of the result is traced (``cv2.findContours``) and mapped back to the
    image's pixel coordinates.

    Returns
    -------
    points : (M, 2) ndarray
        Closed outer contour, pixels ``(u, v)`` of ``grey``, first point not repeated.
    touches_border : bool
        Whether the component touches the image border.

    Raises
    ------
    ContourError
        if nothing is above the threshold.
    """
    g = np.asarray(grey, dtype=np.float32)
    if g.ndim != 2 or g.size == 0:
        raise ContourError(f"expected a 2-D grey image, got shape {g.shape}")
    threshold = float(threshold)
    if not 0.0 < threshold < 1.0:
        raise ContourError(f"threshold must be in (0, 1), got {threshold}")
    if int(upsample) < 1 or int(close_radius) < 0:
        raise ContourError("upsample must be >= 1 and close_radius >= 0")
    upsample, close_radius = int(upsample), int(close_radius)
    mask = (g > threshold).astype(np.uint8)
    if close_radius > 0:
        disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE,
                                         (2 * close_radius + 1, 2 * close_radius + 1))
        # Pad so that the closing does not treat the border as background.
        pad = close_radius + 1
        mp = cv2.copyMakeBorder(mask, pad, pad, pad, pad, cv2.BORDER_REPLICATE)
        mask = cv2.morphologyEx(mp, cv2.MORPH_CLOSE, disk)[pad:-pad, pad:-pad]
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n < 2:
        raise ContourError(f"no pixel above the grey threshold {threshold}: no object")
    k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    comp = (labels == k).astype(np.uint8)
    outer, _ = cv2.findContours(comp, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    filled = np.zeros_like(comp)
    cv2.drawContours(filled, outer, -1, 1, thickness=cv2.FILLED)
    touches = bool(filled[0].any() or filled[-1].any() or filled[:, 0].any()
                   or filled[:, -1].any())
    if upsample > 1:
        h, w = g.shape
        # Fine pixel (a, b) has its centre at coarse ((a + 0.5)/s - 0.5, ...).
        fine_g = cv2.resize(g, (w * upsample, h * upsample), interpolation=cv2.INTER_LINEAR)
        near = cv2.dilate(filled, np.ones((5, 5), np.uint8))
        core = cv2.erode(filled, np.ones((3, 3), np.uint8))
        near_f = cv2.resize(near, (w * upsample, h * upsample),
                            interpolation=cv2.INTER_NEAREST)
        core_f = cv2.resize(core, (w * upsample, h * upsample),
                            interpolation=cv2.INTER_NEAREST)
        fine = (((fine_g > threshold) & (near_f > 0)) | (core_f > 0)).astype(np.uint8)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(fine, connectivity=8)
        k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        fine = (labels == k).astype(np.uint8)
        outer, _ = cv2.findContours(fine, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    c = max(outer, key=cv2.contourArea).reshape(-1, 2).astype(np.float64)
    pts = (c + 0.5) / upsample - 0.5
    if len(pts) < 8:
        raise ContourError(f"the object contour has only {len(pts)} points")
    return pts, touches


def rectified_silhouette_contour(dataset: RingDataset, i: int, threshold: float = 0.19, *,
                                 close_radius: int = 10, upsample: int = 4,
                                 allow_cut: bool = False) -> SilhouetteContour:
    """The object's outer contour in the virtual image of view ``i``.

    The contour is extracted from the real photograph (:func:`silhouette_contour`)
    and its points are mapped with ``H_i``: exact, without the resampling blur of
    warping the image first.

    Parameters
    ----------
    threshold : float
        Grey threshold in [0, 1] (the data set's recipe: 0.19).
    close_radius : int
        Radius, real pixels, of the morphological closing.
    upsample : int
        Sub-pixel factor of the boundary tracing.
    allow_cut : bool
        Return a contour whose silhouette touches the image border (flagged) instead
        of raising.

    Raises
    ------
    ContourError
        if there is no object, or the silhouette touches the image border (views 2
        and 3 by file number) and ``allow_cut`` is false: a cut contour has a
        straight piece along the border and gives wrong epipolar tangents.
    """
    i = _check_index(dataset, i)
    real, touches = silhouette_contour(view_image(dataset, i), threshold,
                                       close_radius=close_radius, upsample=upsample)
    name = dataset.views[i].name
    if touches and not allow_cut:
        raise ContourError(
            f"the silhouette of view {i} ({name}) touches the image border: its contour "
            "is cut and its epipolar tangents may be wrong (pass allow_cut=True to get "
            "it anyway)")
    pts = _apply_homography(dataset.homographies[i], real)
    area = signed_area(pts)
    if area < 0:
        pts, real, area = pts[::-1].copy(), real[::-1].copy(), -area
    return SilhouetteContour(points=pts, real_points=real, touches_border=touches,
                             area=area, threshold=float(threshold))


@dataclass(frozen=True, eq=False)
class TrueEpipoles:
    """Ground-truth epipoles of a view pair in the virtual cameras.

    ``a`` is the "actual" view ``i``, ``d`` the "desired" view ``j``; ``e_a`` is the
    image of the centre of ``j`` in camera ``i``, ``e_d`` that of ``i`` in ``j``.

    Attributes
    ----------
    i, j : int
        View indices.
    rho_a, rho_d : float
        Inverse epipole displacements ``1 / (u_e - u0)``, 1/pixel.
    e_a, e_d : (3,) ndarray
        Homogeneous epipoles ``K_v R_v (C_other - C)`` (pixels, scale of the metric
        baseline).
    baseline_a, baseline_d : (3,) ndarray
        Unit direction of the other centre in the virtual camera frame (x right,
        y down, z forward).
    angle_a, angle_d : float
        The baseline's line direction in the camera's horizontal (x, z) plane,
        degrees in (-90, 90] from the image-right axis towards the optical axis
        (:func:`baseline_angle`).
    """

    i: int
    j: int
    rho_a: float
    rho_d: float
    e_a: np.ndarray
    e_d: np.ndarray
    baseline_a: np.ndarray
    baseline_d: np.ndarray
    angle_a: float
    angle_d: float

    def to_dict(self) -> dict:
        return {"i": self.i, "j": self.j, "rho_a": self.rho_a, "rho_d": self.rho_d,
                "e_a": self.e_a.tolist(), "e_d": self.e_d.tolist(),
                "baseline_a": self.baseline_a.tolist(),
                "baseline_d": self.baseline_d.tolist(),
                "angle_a_deg": self.angle_a, "angle_d_deg": self.angle_d}


def true_epipoles(dataset: RingDataset, i: int, j: int) -> TrueEpipoles:
    """The epipoles of views ``i`` (actual) and ``j`` (desired) from the calibration.

    Computed directly from the projection matrices of the virtual cameras,
    ``e_a = K_v R_v,i [I | -C_i] C_j`` and ``e_d = K_v R_v,j [I | -C_j] C_i`` (not
    through :mod:`epiopt.geometry`, which the tests compare it with).

    Raises
    ------
    DegenerateGeometryError
        if ``i == j``.
    """
    i, j = _check_index(dataset, i), _check_index(dataset, j)
    if i == j:
        raise DegenerateGeometryError(f"views {i} and {j} are the same: no baseline")
    cam = dataset.camera
    out = []
    for a, d in ((i, j), (j, i)):
        Ca, Cd = dataset.views[a].centre, dataset.views[d].centre
        e = dataset.virtual_projection_matrix(a) @ np.append(Cd, 1.0)
        b = dataset.rotations[a] @ (Cd - Ca)
        b = b / np.linalg.norm(b)
        du = e[0] - cam.u0 * e[2]  # (u_e - u0) * w
        rho = math.copysign(math.inf, e[2]) if du == 0 else float(e[2] / du)
        out.append((rho, e, b, math.degrees(math.atan2(b[2], b[0]))))
    (ra, ea, ba, aa), (rd, ed, bd, ad) = out
    return TrueEpipoles(i=i, j=j, rho_a=ra, rho_d=rd, e_a=ea, e_d=ed, baseline_a=ba,
                        baseline_d=bd, angle_a=_line_angle(aa), angle_d=_line_angle(ad))


def _line_angle(deg: float) -> float:
    """An angle of a line (degrees) wrapped to (-90, 90]."""
    w = (deg + 90.0) % 180.0 - 90.0
    return 90.0 if w == -90.0 else w



# ---------------------------------------------------------------- the set, checked


def usable_views(dataset: RingDataset, threshold: float = 0.19
                 ) -> tuple[list[dict], dict[int, SilhouetteContour]]:
    """The views whose silhouettes give trustworthy contours, and those contours.

    A view is usable when its silhouette is in the authors' list of good ones
    (:attr:`RingView.good_silhouette`) and does not touch the image border
    (:attr:`SilhouetteContour.touches_border`).

    Returns
    -------
    (list of dict, dict)
        Per view: ``index``, ``name``, ``touches_border``, ``good_silhouette``,
        ``usable``, ``excluded_because`` (empty when usable), ``n_points``, ``area_px2``;
        and the rectified contours of the usable views by index.
    """
    views, contours = [], {}
    for v in dataset.views:
        c = rectified_silhouette_contour(dataset, v.index, threshold, allow_cut=True)
        usable = v.good_silhouette and not c.touches_border
        why = ("" if usable else "silhouette touches the image border" if c.touches_border
               else "not in the authors' list of good silhouettes")
        views.append({"index": v.index, "name": v.name, "touches_border": c.touches_border,
                      "good_silhouette": v.good_silhouette, "usable": usable,
                      "excluded_because": why, "n_points": len(c.points),
                      "area_px2": c.area})
        if usable:
            contours[v.index] = c
    return views, contours


def virtual_geometry_error(dataset: RingDataset) -> dict:
    """How far the upright virtual poses are from the projection matrices' epipoles.

    Over every ordered view pair: ``max_rel_rho_deviation``, the largest relative
    difference between :func:`true_epipoles` and
    :func:`epiopt.geometry.inverse_displacements` of :attr:`RingDataset.poses`, and
    ``max_horizon_offset_px``, the largest distance of a true epipole from the horizon
    ``v = v0`` (pixels). Both are rounding errors when the rectification is right.
    """
    worst_rel, worst_v = 0.0, 0.0
    for i, j in permutations(range(len(dataset)), 2):
        te = true_epipoles(dataset, i, j)
        ref = np.array(inverse_displacements(dataset.camera, dataset.poses[i],
                                             dataset.poses[j]))
        got = np.array([te.rho_a, te.rho_d])
        worst_rel = max(worst_rel, float(np.max(np.abs(got - ref) / np.abs(ref))))
        for e in (te.e_a, te.e_d):
            worst_v = max(worst_v, abs(e[1] / e[2] - dataset.camera.v0))
    return {"max_rel_rho_deviation": worst_rel, "max_horizon_offset_px": worst_v}


def rotation_sign(dataset: RingDataset, pairs) -> int:
    """The sense of rotation ``sign(alpha_j - alpha_i)`` shared by the view pairs ``(i, j)``.

    The one prior a robot knows from its odometry (``Prior(theta_sign=...)`` of
    :mod:`epiopt.estimation`). Raises :class:`~epiopt.errors.EpioptError` when the pairs
    do not all turn the same way.
    """
    signs = {int(np.sign(wrap_angle(dataset.poses[j].alpha - dataset.poses[i].alpha)))
             for i, j in pairs}
    if len(signs) != 1:
        raise EpioptError(f"the pairs do not all turn the same way: {signs}")
    return signs.pop()


def label_consistency(dataset: RingDataset, i: int, j: int, spline_i, spline_j) -> dict:
    """Outer-tangent labels of a view pair at its true epipoles, against planar motion.

    For planar motion and a known focal length the outer-tangent labels satisfy
    ``eta_d = kappa eta_a`` with ``kappa = sqrt((1 + fu^2 rho_a^2) / (1 + fu^2 rho_d^2))``.
    ``kappa - 1`` is the signal that places a calibrated estimate along the nearly
    symmetric family of solutions; the measured ratios' deviation from ``kappa`` is the
    data's inconsistency (calibration, segmentation, spline fit).

    Parameters
    ----------
    dataset : RingDataset
    i, j : int
        The actual and the desired view.
    spline_i, spline_j : ClosedBSpline
        Their rectified contours, pixels.

    Returns
    -------
    dict
        ``kappa_true``, ``label_ratios`` (``eta_d / eta_a`` per outer tangent) and
        ``ratio_error_pct`` (``100 (ratio / kappa - 1)``).
    """
    cam = dataset.camera
    te = true_epipoles(dataset, i, j)
    kappa = math.sqrt((1 + (cam.fu * te.rho_a) ** 2) / (1 + (cam.fu * te.rho_d) ** 2))
    la = tangent_parameters(spline_i, te.rho_a, cam.principal_point).outer_labels
    ld = tangent_parameters(spline_j, te.rho_d, cam.principal_point).outer_labels
    ratio = ld / la
    return {"kappa_true": kappa, "label_ratios": ratio.tolist(),
            "ratio_error_pct": ((ratio / kappa - 1.0) * 100.0).tolist()}
