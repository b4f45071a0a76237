r"""Optimal servoing to the tracked goal that keeps every object in view: a receding horizon.

At each camera frame the sampled loop (:mod:`epiopt.simulation`, ``[servo] controller =
"mpc"``) solves one optimal-control problem (OCP) on the robot's pose in the odometry
frame and the goal tracked there (:mod:`epiopt.tracking`), and applies the first command
until the next frame (zero-order hold), as it applies every command.

The OCP (multiple shooting, built once per structure and cached)
-----------------------------------------------------------------
Decision variables: the poses ``X_0 .. X_N`` (``[x m, y m, alpha rad]``, world or odometry
frame), the commands ``U_0 .. U_{N-1}`` (:func:`epiopt.robots.world_velocity`: holonomic
``(u_x, u_y, omega)``, unicycle ``(v, omega)``), one slack ``s_k >= 0`` per stage (m) and,
with two objects or more, one slack ``t_k >= 0`` per stage for their gaps (rad).
Parameters: the current pose, the goal pose ``g``, the field of view's half-angles, the
objects (centre and shape matrix, :func:`object_circles`), the leash, and per pair of
objects the order of their images and their least gap.

* Dynamics: ``X_{k+1} = F(X_k, U_k)``, the exact discretisation of the zero-order hold
  over one frame period ``T``: ``substeps`` steps of RK4 on
  :func:`~epiopt.robots.world_velocity` (exact for the holonomic robot, whose velocity is
  constant over a frame; to ~1e-9 m for the unicycle at the default limits).
* Cost: ``sum_k l(X_k, U_k) + terminal_weight * l(X_N, 0) + slack_weight * sum_k (s_k +
  t_k)``, ``l = q_position |p - g_p|^2 + q_heading (1 - cos(alpha - g_alpha)) + r_speed
  |v|^2 + r_omega omega^2`` (the heading error wrapped smoothly; the slack an L1 penalty,
  exact (no slack where the constraints can hold) when ``slack_weight`` exceeds their
  multipliers: the terminal cost pulls with ``2 terminal_weight q_position |p - g|``,
  about 3e3 /m at 1.5 m with the defaults; the default 1e5 is well above it, where
  1e3 let the solver pay 1.2 cm of a border for the goal, ``tests/test_mpc.py``).
* Velocity limits: the loop's (:data:`epiopt.control.SAMPLED_LIMITS` unless set):
  ``u_x^2 + u_y^2 <= v_max^2`` (holonomic) or ``|v| <= v_max`` (unicycle), and
  ``|omega| <= omega_max``.
* Field of view, for every object ``i`` at stages ``k = 1..N``: the object inside the
  four planes through the camera centre that bound the image (its image inside the image)
  with an angular margin: with camera-frame depth ``z_i`` and lateral coordinate ``x_i``
  (image right) of its centre ``c_i`` and the half-angles ``beta = atan(w_side / fu) -
  margin`` (``w_side``: the pixels from the principal point to the right or left border),
  ``z_i sin(beta) - |x_i| cos(beta) >= r_i(n)`` written as two smooth constraints::

      z_i sin(beta_right) - x_i cos(beta_right) + s_k >= r_i(n_right)
      z_i sin(beta_left)  + x_i cos(beta_left)  + s_k >= r_i(n_left)

  where ``r_i(n) = sqrt(n^T A_i n)`` is the object's extent along the border plane's unit
  normal ``n`` (its support; ``A_i`` the shape matrix, :func:`object_circles`): for a
  sphere its radius (its bounding circle in the motion plane), for an ellipsoid its
  exact extent, so that the constraint holds exactly when the silhouette is inside the
  wedge. The same two constraints in the vertical plane (the bottom and top borders,
  the object's height ``h_i`` below the camera) keep it inside the vertical field of
  view (in effect a least depth), and ``z_i + s_k >= min_depth_m`` keeps it ahead.
* The leash, at stages ``k = 1..N``: ``|p_k - g| <= R + s_k``, ``R`` the loop's
  ``max_excursion_m`` beyond the start's distance, less ``LEASH_MARGIN_M``, about the
  tracked goal (the loop stops a run that goes farther from the true goal; a unicycle
  that must turn round would otherwise plan its manoeuvre beyond it).
* Gaps, for every pair of objects at stages ``k = 1..N``: their images' columns apart
  by the loop's least gap between two contours (:data:`MIN_GAP_PX`, over ``fu``) plus
  ``margin_deg``, ``gap_ij + t_k >= least`` (:func:`_pair_gap`: the angle between the
  two nearer tangent columns, the tangents of each footprint in closed form, exact for
  ellipsoids; the order of the two images is the current pose's, which a motion cannot
  swap without an overlap). The loop's gap between the contours is at least the
  columns' (an over-estimate of the danger when one image is below the other): where
  the goal's own columns are closer, ``least`` is the goal's, so that the goal stays
  feasible. Their own slack: a gap out of reach at once does not relax the view.

The slack makes every start feasible: when no motion keeps every object in view (an
object already out of it), the solver still returns the command of least violation,
and the result reports the largest slack (metres; 0 when every constraint holds). The
constraints are exact: the recorded image-border distance of the objects
(:func:`image_border_px`) is at least the margin (``margin_deg * fu`` pixels, about)
wherever the slack is 0 and the tracked goal is the true one.

The solver
----------
IPOPT (``print_level 0``, exact Hessian, warm-started from the previous solution shifted
by one frame, its multipliers too; no NLP scaling: its gradient-based scaling divides the
cost by the slack weight's gradient, 1e3 with the defaults, and loosens the goal's
tolerance as much) or ``sqpmethod`` with ``qrqp``
(:attr:`MpcOptions.solver`). A failed solve gives a result with ``success = False`` and
the solver's status; the loop treats it as a failed frame (``on_failure``), never raises.

The objects
-----------
Which objects the constraints use depends on the measurement (the run's event
``"mpc_objects"`` says which, :func:`epiopt.loop._mpc_objects`):

* ``"ideal"`` / ``"ideal-sampled"`` (and a custom measurement model without silhouette
  edges): the scene's true objects, :func:`object_circles` (centres and exact shape
  matrices, in the odometry frame, which the loop's odometry makes the world frame): the
  ideal measurements know the scene, so this is their model.
* ``"contours"`` / ``"image"``: objects located from the images only
  (:class:`ImageObjects`). Known: the camera's intrinsics (the principal point the
  pipeline assumes), the robot's odometry and the goal tracked in its frame
  (:mod:`epiopt.tracking`). Estimated: each object as an ellipsoid of revolution about
  the vertical: its footprint circle (centre, radius) tangent to the rays of its
  silhouette's left and right edges (:func:`epiopt.landmarks.tangent_circle`) seen from
  the desired view (at the tracked goal) and a window of current and past frames (at
  their odometry poses), its radius then raised to reach every edge ray of the frames,
  and its vertical centre and semi-axis from the top and bottom edges and the circle's
  depth (:func:`vertical_extent`). The model is refreshed every frame (the tracked goal
  moves); the rows have the form of :func:`object_circles` with ``A = diag(r^2, r^2,
  a^2)``, so the constraints are those above, exact for the estimated model (for a
  sphere, exact contours give the sphere itself; for an ellipsoid, the circle reaches
  the silhouette's edges seen so far, not a bound of its extent in the directions not
  seen; the tracked goal's error moves the whole model). Until the model exists (fewer
  than two views with enough parallax) the MPC is not used: the robot moves along its
  optical axis for the parallax.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from . import tables
from .errors import DegenerateGeometryError, ScenarioError, SceneError
from .geometry import Camera
from .landmarks import column_ray, tangent_circle
from .robots import check_robot, command_size, world_velocity

__all__ = ["MIN_GAP_PX", "MPC_SOLVERS", "ImageObjects", "MpcController", "MpcOptions",
           "MpcResult", "column_extents", "fov_constants", "fov_margins", "image_border_px",
           "object_circles", "shift_guess", "solve_time_benchmark", "step_function",
           "vertical_extent"]

#: Solvers of the OCP.
MPC_SOLVERS = ("ipopt", "sqpmethod")

_POS = tables.real(positive=True)
_NONNEG = tables.real(nonneg=True)

#: IPOPT statuses that give a usable command.
_OK_STATUS = {"Solve_Succeeded", "Solved_To_Acceptable_Level"}
#: Largest violation of a constraint or bound of the last iterate of a solve that reached
#: its iteration limit for its command to be used: 0.1 mm (1e-4 rad) in the predicted
#: poses, a hundredth of the loop's position tolerance (the limits and the view hold).
_FEASIBLE_TOL = 1e-4


@dataclass(frozen=True)
class MpcOptions:
    """Settings of the receding-horizon controller (``[servo] mpc = {...}``).

    Each field's meaning and unit are its ``doc`` (module docstring for the OCP).
    """

    horizon: int = tables.param(15, doc="frames in the horizon", check=tables.integer(2))
    substeps: int = tables.param(4, doc="RK4 steps per frame of the discretisation",
                                 check=tables.integer(1))
    q_position: float = tables.param(10.0, doc="weight of the squared position error, 1/m^2",
                                     check=_POS)
    q_heading: float = tables.param(2.0, doc="weight of 1 - cos(heading error)", check=_POS)
    r_speed: float = tables.param(1.0, doc="weight of the squared speed, (s/m)^2",
                                  check=_NONNEG)
    r_omega: float = tables.param(0.2, doc="weight of the squared turn rate, (s/rad)^2",
                                  check=_NONNEG)
    terminal_weight: float = tables.param(100.0, doc="terminal cost: this times the stage "
                                          "cost of the last pose", check=_NONNEG)
    margin_deg: float = tables.param(0.5, doc="angular margin inside the field of view, deg",
                                     check=_NONNEG)
    located_margin_deg: float = tables.param(
        3.0, doc="the margin with objects located from the images (estimates), deg; near "
        "the goal at most half the desired image's least border distance", check=_NONNEG)
    min_depth_m: float = tables.param(0.2, doc="least depth of an object's centre, m",
                                      check=_POS)
    slack_weight: float = tables.param(
        1e5, doc="exact penalty of the slack, 1/m (of the gaps' slack, 1/rad)", check=_POS)
    solver: str = tables.param("ipopt", doc=f"one of {MPC_SOLVERS}",
                               check=tables.choice(MPC_SOLVERS))
    max_iter: int = tables.param(200, doc="solver iteration limit per frame",
                                 check=tables.integer(1))

    def __post_init__(self) -> None:
        tables.check_fields(self, ScenarioError)
        for name in ("margin_deg", "located_margin_deg"):
            if getattr(self, name) >= 15.0:
                raise ScenarioError(f"mpc {name} must be below 15 deg, got "
                                    f"{getattr(self, name)}")

    @classmethod
    def from_dict(cls, table: dict) -> MpcOptions:
        """From ``[servo] mpc``; an unknown key is a :class:`ScenarioError`."""
        tables.Table(table, "[servo] mpc", ScenarioError).check_keys(
            optional=cls.__dataclass_fields__)
        return cls(**table)


@dataclass(frozen=True)
class MpcResult:
    """One solve of the OCP.

    Attributes
    ----------
    command : tuple of float
        The first command (the robot's components, :data:`epiopt.robots.COMMAND_NAMES`).
    path : ndarray, shape (N + 1, 3)
        The predicted poses ``[x m, y m, alpha rad]`` at the frames of the horizon.
    commands : ndarray, shape (N, n_u)
        The predicted commands.
    solve_time_s : float
        Wall time of the solve, seconds.
    iterations : int
    status : str
        The solver's return status (``"Solve_Succeeded"``, ...).
    success : bool
        The command is usable (the solver converged, to its tolerance or its acceptable
        level, with a finite solution; or, warm-started from the last frame's plan, it
        reached its iteration limit at an iterate that satisfies every constraint and
        bound: a real-time MPC acts on a feasible continuation of a converged plan, and
        the next frame plans again; near the goal the unicycle's lateral centimetre is
        where IPOPT runs out of iterations). A cold solve cut short is a failure.
    slack : float
        Largest slack of the field-of-view (and leash) constraints, metres (0: all hold).
    cost : float
    gap_slack : float
        Largest slack of the gaps between the objects' images, radians (0: all hold).
    """

    command: tuple
    path: np.ndarray
    commands: np.ndarray
    solve_time_s: float
    iterations: int
    status: str
    success: bool
    slack: float
    cost: float = math.nan
    gap_slack: float = 0.0


# ---------------------------------------------------------------- the geometry

def fov_constants(camera: Camera, margin_deg: float) -> np.ndarray:
    """``[sin, cos]`` of the wedge's right, left, bottom and top half-angles (8 numbers).

    A half-angle is ``atan(pixels from the principal point to that border / focal
    length) - margin`` (the borders at ``-0.5`` and ``width - 0.5``, as in
    :meth:`epiopt.scene.Scene.visibility`).
    """
    m = math.radians(margin_deg)
    sides = (camera.width - 0.5 - camera.u0, camera.u0 + 0.5,
             camera.height - 0.5 - camera.v0, camera.v0 + 0.5)
    focal = (camera.fu, camera.fu, camera.fv, camera.fv)
    out = []
    for w, f in zip(sides, focal):
        b = math.atan2(w, f) - m
        if b <= 0:
            raise ScenarioError(f"mpc margin_deg {margin_deg} leaves no field of view")
        out += [math.sin(b), math.cos(b)]
    return np.array(out)


def object_circles(scene) -> np.ndarray:
    """The objects of ``scene`` as the OCP's parameters, shape (n, 9).

    Rows ``[c_x, c_y, c_z (m), A_xx, A_xy, A_yy, A_xz, A_yz, A_zz (m^2)]``: the centre
    (world frame; ``c_z`` the height above the camera plane) and the shape matrix
    ``A = R S^2 R^T`` (:meth:`epiopt.scene.Sphere.shape_matrix`), whose support
    ``sqrt(n^T A n)`` is the object's extent along a unit normal ``n``. The scene's true
    objects (the module docstring says for which measurements this is a model).
    """
    rows = []
    for obj in scene.objects:
        c = np.asarray(obj.center, dtype=float)
        A = obj.shape_matrix()
        rows.append([c[0], c[1], c[2], A[0, 0], A[0, 1], A[1, 1], A[0, 2], A[1, 2], A[2, 2]])
    return np.array(rows, dtype=float).reshape(-1, _N_OBJ)


#: Parameters per object (:func:`object_circles`).
_N_OBJ = 9

#: The leash's radius when there is none, metres (no pose of a horizon gets that far).
_NO_LEASH_M = 1e3

#: The loop's least gap between two objects' images, pixels (the default ``min_gap`` of
#: :meth:`epiopt.scene.Scene.visibility`, which the loop checks); the OCP keeps the
#: images this far apart plus ``margin_deg``.
MIN_GAP_PX = 2.0

#: The least gap of a pair the OCP does not keep apart, radians (below any gap).
_NO_GAP = -10.0


def image_border_px(scene, pose) -> float:
    """Least distance (pixels) from an object's image to the image border at ``pose``.

    The bounding boxes of the exact apparent contours (:meth:`epiopt.scene.Scene.visibility`);
    negative when an object reaches past the border, NaN when one is behind the camera.
    """
    cam = scene.camera
    try:
        vis = scene.visibility(pose)
    except SceneError:
        return math.nan
    return float(min((min(v.bbox[0] + 0.5, cam.width - 0.5 - v.bbox[1], v.bbox[2] + 0.5,
                          cam.height - 0.5 - v.bbox[3]) for v in vis.objects),
                     default=math.nan))


def fov_margins(path: np.ndarray, objects: np.ndarray, trig: np.ndarray) -> np.ndarray:
    """Signed distances (m) of each object to each border plane of the wedge, per pose.

    ``path``: poses ``(K, 3)``; returns ``(K, n, 4)`` (right, left, bottom, top): positive
    inside the field of view with its margin (numpy twin of the OCP's constraints).
    """
    out = np.empty((len(path), len(objects), 4))
    for k, pose in enumerate(np.asarray(path, dtype=float)):
        for i, o in enumerate(objects):
            out[k, i] = [float(v) for v in _border_distances(pose, o, trig, np)]
    return out


def _border_distances(pose, obj, trig, lib):
    """The four constraint values of one object at one pose (numpy or CasADi)."""
    ca_, sa_ = lib.cos(pose[2]), lib.sin(pose[2])
    cx, cy, cz, axx, axy, ayy, axz, ayz, azz = (obj[j] for j in range(_N_OBJ))
    dx, dy = cx - pose[0], cy - pose[1]
    z = dx * ca_ + dy * sa_  # depth along the optical axis (d = (cos, sin, 0))
    xl = dx * sa_ - dy * ca_  # lateral, image right (r = (sin, -cos, 0))
    dad = axx * ca_ * ca_ + 2 * axy * ca_ * sa_ + ayy * sa_ * sa_  # d^T A d
    rar = axx * sa_ * sa_ - 2 * axy * ca_ * sa_ + ayy * ca_ * ca_  # r^T A r
    dar = (axx - ayy) * ca_ * sa_ + axy * (sa_ * sa_ - ca_ * ca_)  # d^T A r
    daz = axz * ca_ + ayz * sa_  # d^T A e_z
    out = []
    for (sb, cb), lat in (((trig[0], trig[1]), 1.0), ((trig[2], trig[3]), -1.0)):
        # normal sin(b) d - lat cos(b) r of the right (left) border plane
        support = lib.sqrt(sb * sb * dad - 2 * lat * sb * cb * dar + cb * cb * rar)
        out.append(z * sb - lat * xl * cb - support)
    for (sb, cb), up in (((trig[4], trig[5]), -1.0), ((trig[6], trig[7]), 1.0)):
        # normal sin(b) d - up cos(b) e_z of the bottom (top) border plane
        support = lib.sqrt(sb * sb * dad - 2 * up * sb * cb * daz + cb * cb * azz)
        out.append(z * sb - up * cz * cb - support)
    return out


def _tangents(p1, p2, b11, b12, b22, lib):
    """An object's angle and its tangents seen in a plane through the camera centre.

    ``(p1, p2)``: its centre on the plane's two axes (metres), ``b``: the shape matrix of
    its projection on the plane (m^2: the block of ``A`` on the plane's axes, whose
    support is the object's along every normal in the plane). Returns ``(theta, plus,
    minus)``: the centre's angle ``atan2(p2, p1)`` and the angles from it to the two
    tangent lines through the camera centre, towards ``+theta`` and ``-theta`` (radians,
    positive). In the frame of the line of sight (``e1`` along it, ``e2`` a quarter turn
    towards ``+theta``, ``rho`` the distance) the tangent at ``tan(psi) = tau`` solves
    ``(rho^2 - a11) tau^2 + 2 a12 tau - a22 = 0`` (``a_ij = e_i^T b e_j``); a circle
    gives ``asin(r / rho)`` both ways. Numbers or CasADi.
    """
    rho2 = p1 * p1 + p2 * p2
    a11 = (b11 * p1 * p1 + 2 * b12 * p1 * p2 + b22 * p2 * p2) / rho2
    a22 = (b11 * p2 * p2 - 2 * b12 * p1 * p2 + b22 * p1 * p1) / rho2
    a12 = ((b22 - b11) * p1 * p2 + b12 * (p1 * p1 - p2 * p2)) / rho2
    den = rho2 - a11
    # (negative only with the camera inside the footprint, :func:`_outside`)
    root = lib.sqrt(lib.fmax(a12 * a12 + den * a22, 0.0) + 1e-18)
    return lib.arctan2(p2, p1), lib.arctan2(root - a12, den), lib.arctan2(root + a12, den)


def _columns(pose, obj, lib):
    """The tangents (:func:`_tangents`) of an object's image columns seen from ``pose``:
    an image column is a vertical plane through the camera centre (the camera is
    upright), so they are the tangents of its footprint (``A``'s horizontal block) in
    the motion plane (angles counter-clockwise: to the image left)."""
    return _tangents(obj[0] - pose[0], obj[1] - pose[1], obj[3], obj[4], obj[5], lib)


def _pair_gap(pose, obj_i, obj_j, sigma, lib):
    """Angular gap (radians; negative: overlap) between the image columns of two objects
    seen from ``pose``, ``sigma = +1`` when ``j`` is left of ``i`` in the image, -1 when
    right. The loop's gap between their contours is at least it in pixels times the
    focal length (``fu |tan a - tan b| >= fu |a - b|``)."""
    ti, tj = _columns(pose, obj_i, lib), _columns(pose, obj_j, lib)
    di = (obj_i[0] - pose[0], obj_i[1] - pose[1])
    dj = (obj_j[0] - pose[0], obj_j[1] - pose[1])
    between = lib.arctan2(di[0] * dj[1] - di[1] * dj[0], di[0] * dj[0] + di[1] * dj[1])
    up, down = 0.5 * (1 + sigma), 0.5 * (1 - sigma)
    return sigma * between - (up * ti[1] + down * ti[2]) - (up * tj[2] + down * tj[1])


def _outside(pose, obj) -> bool:
    """The camera at ``pose`` is outside the object's footprint (a model of the images
    may put it inside, where no column is tangent)."""
    d = np.asarray(obj[:2], dtype=float) - np.asarray(pose[:2], dtype=float)
    A = np.array([[obj[3], obj[4]], [obj[4], obj[5]]], dtype=float)
    try:
        return float(d @ np.linalg.solve(A, d)) > 1.0
    except np.linalg.LinAlgError:
        return False


def _order(pose, obj_i, obj_j) -> float:
    """+1 when object ``j`` is left of ``i`` in the image seen from ``pose``, else -1."""
    di, dj = obj_i[:2] - pose[:2], obj_j[:2] - pose[:2]
    return 1.0 if di[0] * dj[1] - di[1] * dj[0] >= 0 else -1.0


def column_extents(pose, objects: np.ndarray, u0: float, fu: float) -> np.ndarray:
    """The leftmost and rightmost image columns (pixels) of each object seen from
    ``pose`` (``[x m, y m, alpha rad]``; ``objects``: rows of :func:`object_circles`;
    ``u0``, ``fu``: principal point column and focal length, pixels): shape (n, 2), the
    numpy twin of the OCP's gap constraints (:func:`_columns`)."""
    out = []
    for obj in np.asarray(objects, dtype=float).reshape(-1, _N_OBJ):
        beta, left, right = _columns(pose, obj, np)
        gamma = math.remainder(float(beta) - float(pose[2]), 2 * math.pi)
        out.append([u0 - fu * math.tan(gamma + left), u0 - fu * math.tan(gamma - right)])
    return np.array(out).reshape(-1, 2)


# ---------------------------------------------------------------- objects from the images

def vertical_extent(depth: float, radius: float, v_top: float, v_bottom: float, v0: float,
                    fv: float) -> tuple[float, float]:
    """Height of the centre and vertical semi-axis (m) of an ellipsoid of revolution.

    The ellipsoid ``A = diag(r^2, r^2, a^2)`` of horizontal radius ``radius`` whose
    centre is ``depth`` metres ahead along the optical axis, tangent to the planes of
    the image rows ``v_top`` and ``v_bottom`` (pixels): the row ``v`` is the plane
    ``-h = b z`` (``b = (v - v0) / fv``, ``h`` the height above the camera plane), and
    tangency is ``s - b z = +-sqrt(a^2 + b^2 r^2)`` (``s = -c_z``; ``+`` at the top),
    solved in closed form. Returns ``(c_z, a)``.

    Raises
    ------
    DegenerateGeometryError
        for a non-positive depth or no such ellipsoid (``a^2 <= 0``).
    """
    bt, bb = (v_top - v0) / fv, (v_bottom - v0) / fv
    D = (bb - bt) * depth
    if not (depth > 0 and D > 0):
        raise DegenerateGeometryError(f"no vertical extent at depth {depth:.3g} m with rows "
                                      f"{v_top:.4g}, {v_bottom:.4g} px")
    root_top = 0.5 * (D + (bt * bt - bb * bb) * radius * radius / D)
    a2 = root_top * root_top - bt * bt * radius * radius
    if not (root_top > 0 and a2 > 0):
        raise DegenerateGeometryError(f"the rows {v_top:.4g}, {v_bottom:.4g} px give no "
                                      f"ellipsoid of radius {radius:.3g} m")
    return -(bt * depth + root_top), math.sqrt(a2)


class ImageObjects:
    """The objects located from their silhouettes' edges in the images (module docstring).

    Parameters
    ----------
    desired_edges : sequence of [u_left, u_right, v_top, v_bottom]
        The desired view's silhouette extents per object, pixels
        (:attr:`epiopt.measurement.ContourMeasurement.desired_edges`).
    principal_point : (float, float)
        ``(u0, v0)`` the pipeline assumes, pixels.
    focal : (float, float)
        ``(fu, fv)``, pixels.
    window : int
        Current and past views kept (the oldest dropped).
    min_baseline_m : float
        A frame's view is kept when its camera centre is at least this far from the
        last kept one's (metres), so that a robot at rest does not fill the window.
    min_parallax_deg : float
        An estimate is used only when the views see the circle's centre from directions
        this far apart at least (degrees); otherwise the previous one is kept.

    Attributes
    ----------
    views : list of (pose, edges)
        The kept views (odometry poses ``[x m, y m, alpha rad]``).
    rows : ndarray, shape (n, 9), or None
        The last estimate in the form of :func:`object_circles` (None before the first).
    """

    def __init__(self, desired_edges, principal_point, focal, *, window: int = 8,
                 min_baseline_m: float = 0.02, min_parallax_deg: float = 2.0) -> None:
        self.desired_edges = np.asarray(desired_edges, dtype=float).reshape(-1, 4)
        self.u0, self.v0 = (float(v) for v in principal_point)
        self.fu, self.fv = (float(v) for v in focal)
        self.window = int(window)
        self.min_baseline_m = float(min_baseline_m)
        self.min_parallax = math.radians(min_parallax_deg)
        self.views: list[tuple[np.ndarray, np.ndarray]] = []
        self.rows: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.desired_edges)

    def add_view(self, pose, edges) -> bool:
        """Keep a frame's view (odometry pose, silhouette extents); True when kept."""
        pose = np.asarray(pose, dtype=float)[:3].copy()
        edges = np.asarray(edges, dtype=float)
        if edges.shape != self.desired_edges.shape or not np.all(np.isfinite(edges)):
            return False
        if self.views and math.hypot(*(pose[:2] - self.views[-1][0][:2])) \
                < self.min_baseline_m:
            return False
        self.views.append((pose, edges))
        del self.views[:-self.window]
        return True

    def _one(self, j: int, goal: np.ndarray) -> list[float] | None:
        views = [(goal, self.desired_edges[j])] + [(p, e[j]) for p, e in self.views]
        try:
            c, r = tangent_circle([(p, e[0], e[1]) for p, e in views], self.u0, self.fu)
        except DegenerateGeometryError:
            return None
        # the radius that reaches every edge ray of the frames (the least-squares circle
        # of a non-circular footprint falls short of some: the object reaches further);
        # not the desired view's, whose pose is the tracked goal's estimate
        for p, e in views[1:]:
            for u, side in ((e[0], -1.0), (e[1], 1.0)):
                o, d = column_ray(p, u, self.u0, self.fu)
                r = max(r, float(-side * (d[1] * (c[0] - o[0]) - d[0] * (c[1] - o[1]))))
        bearings = [math.atan2(c[1] - p[1], c[0] - p[0]) for p, _ in views]
        spread = max(abs(math.remainder(a - b, 2 * math.pi)) for a in bearings
                     for b in bearings)
        if spread < self.min_parallax:
            return None
        heights, axes = [], []
        for p, e in views:
            depth = (c[0] - p[0]) * math.cos(p[2]) + (c[1] - p[1]) * math.sin(p[2])
            try:
                cz, a = vertical_extent(depth, r, e[2], e[3], self.v0, self.fv)
            except DegenerateGeometryError:
                continue
            heights.append(cz)
            axes.append(a)
        if not heights:
            return None
        a = float(np.mean(axes))
        return [float(c[0]), float(c[1]), float(np.mean(heights)), r * r, 0.0, r * r,
                0.0, 0.0, a * a]

    def update(self, goal) -> np.ndarray | None:
        """The objects seen from the desired view at the tracked ``goal`` (odometry frame)
        and the kept views: rows of :func:`object_circles`; an object whose views do
        not determine it keeps its previous row; None until every object has one."""
        goal = np.asarray(goal, dtype=float)[:3]
        rows = []
        for j in range(len(self)):
            row = self._one(j, goal) if self.views else None
            if row is None:
                if self.rows is None:
                    return None
                row = list(self.rows[j])
            rows.append(row)
        self.rows = np.array(rows, dtype=float).reshape(-1, _N_OBJ)
        return self.rows


# ---------------------------------------------------------------- the OCP

@functools.cache
def step_function(robot: str, period: float, substeps: int) -> ca.Function:
    """``F(x, u) -> x_next``: RK4 on the robot's kinematics over one held command."""
    n_u = command_size(robot)
    x = ca.SX.sym("x", 3)
    u = ca.SX.sym("u", n_u)
    h = period / substeps

    def f(s):
        return ca.vertcat(*world_velocity(robot, s[2], ca.vertsplit(u)))

    s = x
    for _ in range(substeps):
        k1 = f(s)
        k2 = f(s + 0.5 * h * k1)
        k3 = f(s + 0.5 * h * k2)
        k4 = f(s + h * k3)
        s = s + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function(f"mpc_step_{robot}", [x, u], [s], ["x", "u"], ["x_next"])


@dataclass
class _Problem:
    solver: ca.Function
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    n_u: int
    horizon: int
    n_obj: int


def _layout(n_x: int, n_u: int, N: int, n_slack: int = 1):
    """Offsets of the poses, commands and slacks in the decision vector, and its size
    (``n_slack`` slacks per stage: the field of view's, and the gaps' when there are two
    objects or more)."""
    i_x = 0
    i_u = n_x * (N + 1)
    i_s = i_u + n_u * N
    return i_x, i_u, i_s, i_s + n_slack * N


def _n_slack(n_obj: int) -> int:
    return 2 if n_obj > 1 else 1


def _pairs(n_obj: int) -> list[tuple[int, int]]:
    return [(i, j) for i in range(n_obj) for j in range(i + 1, n_obj)]


@functools.cache
def _problem(robot: str, period: float, n_obj: int, limits: tuple[float, float],
             options: MpcOptions) -> _Problem:
    """The NLP of one structure (robot, horizon, objects, limits, options), built once."""
    n_u = command_size(robot)
    N = options.horizon
    m = _n_slack(n_obj)
    pairs = _pairs(n_obj)
    _, i_u, i_s, n_w = _layout(3, n_u, N, m)
    w = ca.SX.sym("w", n_w)
    X = [w[3 * k:3 * k + 3] for k in range(N + 1)]
    U = [w[i_u + n_u * k:i_u + n_u * (k + 1)] for k in range(N)]
    S = [w[i_s + k] for k in range(N)]
    S_gap = [w[i_s + N + k] for k in range(N)] if m > 1 else []
    i_o = 14 + _N_OBJ * n_obj
    n_p = i_o + 1 + 2 * len(pairs)
    p = ca.SX.sym("p", n_p)
    x0, goal, trig = p[0:3], p[3:6], ca.vertsplit(p[6:14])
    leash = p[i_o]
    gaps = [ca.vertsplit(p[i_o + 1 + 2 * q:i_o + 3 + 2 * q]) for q in range(len(pairs))]
    objs = [ca.vertsplit(p[14 + _N_OBJ * i:14 + _N_OBJ * (i + 1)]) for i in range(n_obj)]
    F = step_function(robot, period, options.substeps)

    def stage(xk, uk):
        e = xk[:2] - goal[:2]
        c = options.q_position * ca.dot(e, e) + options.q_heading * (1 - ca.cos(xk[2] - goal[2]))
        if uk is not None:
            v2 = uk[0] ** 2 + (uk[1] ** 2 if robot == "holonomic" else 0)
            c += options.r_speed * v2 + options.r_omega * uk[n_u - 1] ** 2
        return c

    J = 0
    g, lbg, ubg = [X[0] - x0], [0.0] * 3, [0.0] * 3
    v_max, w_max = limits
    for k in range(N):
        J += stage(X[k], U[k]) + options.slack_weight * (S[k] + (S_gap[k] if S_gap else 0))
        g.append(X[k + 1] - F(X[k], U[k]))
        lbg += [0.0] * 3
        ubg += [0.0] * 3
        if robot == "holonomic" and math.isfinite(v_max):
            g.append(U[k][0] ** 2 + U[k][1] ** 2)
            lbg.append(-math.inf)
            ubg.append(v_max ** 2)
        xk = ca.vertsplit(X[k + 1])
        # the leash: within its radius of the goal (softened by the stage's slack)
        ek = X[k + 1][:2] - goal[:2]
        g.append(leash - ca.sqrt(ca.dot(ek, ek) + 1e-12) + S[k])
        lbg.append(0.0)
        ubg.append(math.inf)
        for obj in objs:
            dist = _border_distances(xk, obj, trig, ca)
            z = (obj[0] - xk[0]) * ca.cos(xk[2]) + (obj[1] - xk[1]) * ca.sin(xk[2])
            g += [d + S[k] for d in dist] + [z + S[k] - options.min_depth_m]
            lbg += [0.0] * 5
            ubg += [math.inf] * 5
        # the objects' images apart (the loop's least gap plus the margin), softened by
        # the stage's own slack (radians; one an unreachable gap cannot lend to the view)
        for (i, j), (sigma, least) in zip(pairs, gaps, strict=True):
            g.append(_pair_gap(xk, objs[i], objs[j], sigma, ca) - least + S_gap[k])
            lbg.append(0.0)
            ubg.append(math.inf)
    J += options.terminal_weight * stage(X[N], None)
    lbx = np.full(n_w, -np.inf)
    ubx = np.full(n_w, np.inf)
    for k in range(N):
        sl_u = slice(i_u + n_u * k, i_u + n_u * (k + 1))
        lo = [-v_max, -v_max, -w_max] if robot == "holonomic" else [-v_max, -w_max]
        lbx[sl_u] = lo
        ubx[sl_u] = [-v for v in lo]
    lbx[i_s:] = 0.0
    nlp = {"x": w, "p": p, "f": J, "g": ca.vertcat(*g)}
    name = f"mpc_{robot}_{N}_{n_obj}"
    if options.solver == "ipopt":
        opts = {"print_time": False, "ipopt": {
            "print_level": 0, "sb": "yes", "max_iter": options.max_iter, "tol": 1e-8,
            "acceptable_tol": 1e-6, "warm_start_init_point": "yes",
            "warm_start_bound_push": 1e-9, "warm_start_mult_bound_push": 1e-9,
            "mu_init": 1e-3, "nlp_scaling_method": "none"}}
        solver = ca.nlpsol(name, "ipopt", nlp, opts)
    else:
        opts = {"print_time": False, "print_header": False, "print_iteration": False,
                "print_status": False, "qpsol": "qrqp", "max_iter": options.max_iter,
                "qpsol_options": {"print_iter": False, "print_header": False,
                                  "error_on_fail": False},
                "error_on_fail": False}
        solver = ca.nlpsol(name, "sqpmethod", nlp, opts)
    return _Problem(solver, lbx, ubx, np.array(lbg), np.array(ubg), n_u, N, n_obj)


def shift_guess(w: np.ndarray, n_u: int, N: int) -> np.ndarray:
    """A solution shifted by one stage (the last pose, command and slacks repeated)."""
    _, i_u, i_s, _ = _layout(3, n_u, N)
    X = w[:i_u].reshape(N + 1, 3)
    U = w[i_u:i_s].reshape(N, n_u)
    S = w[i_s:].reshape(-1, N)  # one row per kind of slack
    X = np.vstack([X[1:], X[-1:]])
    U = np.vstack([U[1:], U[-1:]])
    S = np.hstack([S[:, 1:], S[:, -1:]])
    return np.concatenate([X.ravel(), U.ravel(), S.ravel()])


@dataclass
class MpcController:
    """The receding-horizon controller of one run (module docstring).

    Parameters
    ----------
    robot : {"holonomic", "unicycle"}
    camera : Camera
    period : float
        The frame period, seconds (one stage of the horizon).
    limits : (float, float)
        ``(v_max m/s, omega_max rad/s)``.
    circles : ndarray, shape (n, 9)
        :func:`object_circles` (``n = 0``: no visibility constraint).
    options : MpcOptions
    """

    robot: str
    camera: Camera
    period: float
    limits: tuple
    circles: np.ndarray
    options: MpcOptions = field(default_factory=MpcOptions)
    _guess: tuple | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        check_robot(self.robot)
        self.circles = np.asarray(self.circles, dtype=float).reshape(-1, _N_OBJ)
        self.limits = tuple(float(v) for v in self.limits)
        if not all(math.isfinite(v) and v > 0 for v in self.limits):
            raise ScenarioError(f"the MPC needs finite positive velocity limits, got "
                                f"{self.limits}")
        self._trig = fov_constants(self.camera, self.options.margin_deg)
        self._least_gap = MIN_GAP_PX / self.camera.fu + math.radians(self.options.margin_deg)
        self.problem = _problem(self.robot, float(self.period), len(self.circles),
                                self.limits, self.options)

    def set_margin(self, margin_deg: float) -> None:
        """The angular margin inside the field of view of the next solves, degrees
        (``options.margin_deg`` at construction)."""
        self._trig = fov_constants(self.camera, margin_deg)

    def reset(self) -> None:
        """Forget the warm start."""
        self._guess = None

    def set_objects(self, circles) -> None:
        """The objects of the next solves (rows of :func:`object_circles`, as many as the
        problem was built for), for example :meth:`ImageObjects.update`'s."""
        circles = np.asarray(circles, dtype=float).reshape(-1, _N_OBJ)
        if len(circles) != self.problem.n_obj or not np.all(np.isfinite(circles)):
            raise ScenarioError(f"the MPC was built for {self.problem.n_obj} objects, got "
                                f"{len(circles)} (or non-finite rows)")
        self.circles = circles

    def _gaps(self, pose, goal) -> np.ndarray:
        """Per pair of objects, the order of their images seen from ``pose`` (which the
        gap constraints keep, :func:`_pair_gap`) and the least gap (radians): the loop's
        plus the margin, or the gap at the ``goal`` when that is less (the goal stays
        feasible); none (:data:`_NO_GAP`) when the pose or the goal is inside either
        footprint. Shape (pairs, 2)."""
        out = []
        for i, j in _pairs(len(self.circles)):
            a, b = self.circles[i], self.circles[j]
            if not all(_outside(q, o) for q in (pose, goal) for o in (a, b)):
                out.append([1.0, _NO_GAP])
                continue
            at_goal = float(_pair_gap(goal, a, b, _order(goal, a, b), np))
            out.append([_order(pose, a, b), min(self._least_gap, at_goal)])
        return np.array(out, dtype=float).reshape(-1, 2)

    def view_violation(self, pose) -> float:
        """How far ``pose`` (``[x m, y m, alpha rad]``) breaks the OCP's constraints on the
        objects: the sum of the violations of the field of view and the least depth
        (metres) and of the gaps between the objects' images (radians); 0 when all hold."""
        pose = np.asarray(pose, dtype=float)[:3]
        total = 0.0
        for obj in self.circles:
            dist = _border_distances(pose, obj, self._trig, np)
            z = (obj[0] - pose[0]) * math.cos(pose[2]) + (obj[1] - pose[1]) * math.sin(pose[2])
            total += sum(max(0.0, -float(d)) for d in dist)
            total += max(0.0, self.options.min_depth_m - float(z))
        for i, j in _pairs(len(self.circles)):
            a, b = self.circles[i], self.circles[j]
            if _outside(pose, a) and _outside(pose, b):
                gap = float(_pair_gap(pose, a, b, _order(pose, a, b), np))
                total += max(0.0, self._least_gap - gap)
        return total

    def _initial_guess(self, pose: np.ndarray) -> np.ndarray:
        pr = self.problem
        _, i_u, _, n_w = _layout(3, pr.n_u, pr.horizon, _n_slack(pr.n_obj))
        w = np.zeros(n_w)
        w[:i_u] = np.tile(pose, pr.horizon + 1)
        return w

    def solve(self, pose, goal, leash_m: float = math.inf) -> MpcResult:
        """The OCP from ``pose`` to ``goal`` (``[x m, y m, alpha rad]``, same frame).

        ``leash_m``: the largest distance of the planned poses from ``goal``, metres (a
        soft constraint, as the field of view; ``inf``: none)."""
        pr = self.problem
        pose = np.asarray(pose, dtype=float)[:3]
        goal = np.asarray(goal, dtype=float)[:3].copy()
        # the goal's heading taken within half a turn of the pose's (the cost is periodic;
        # the start of the guess and of the solution then agree)
        goal[2] = pose[2] + math.remainder(goal[2] - pose[2], 2 * math.pi)
        leash = float(leash_m) if math.isfinite(leash_m) else _NO_LEASH_M
        p = np.concatenate([pose, goal, self._trig, self.circles.ravel(),
                            [leash], self._gaps(pose, goal).ravel()])
        if self._guess is None:
            w0, lam_x, lam_g = self._initial_guess(pose), None, None
        else:
            w0, lam_x, lam_g = self._guess
            w0 = shift_guess(w0, pr.n_u, pr.horizon)
            # the headings of the guess follow the pose's turn count
            _, i_u, _, _ = _layout(3, pr.n_u, pr.horizon)
            X = w0[:i_u].reshape(-1, 3)
            X[:, 2] += 2 * math.pi * round((pose[2] - X[0, 2]) / (2 * math.pi))
            X[0] = pose
            w0[:i_u] = X.ravel()
        args = {"x0": w0, "p": p, "lbx": pr.lbx, "ubx": pr.ubx, "lbg": pr.lbg,
                "ubg": pr.ubg}
        if lam_x is not None:
            args["lam_x0"], args["lam_g0"] = lam_x, lam_g
        t0 = time.perf_counter()
        try:
            sol = pr.solver(**args)
            stats = pr.solver.stats()
            status = str(stats.get("return_status", ""))
            ok = bool(stats.get("success", False)) or status in _OK_STATUS
        except RuntimeError as exc:  # a solver that raises: a clear status, no traceback
            sol, stats, ok = None, {}, False
            status = f"error: {str(exc).strip().splitlines()[-1][:120]}"
        dt = time.perf_counter() - t0
        N, n_u = pr.horizon, pr.n_u
        if sol is None:
            self._guess = None
            return MpcResult(tuple([0.0] * n_u), np.full((N + 1, 3), np.nan),
                             np.full((N, n_u), np.nan), dt, 0, status, False, math.nan)
        w = np.array(sol["x"]).ravel()
        if not ok and status == "Maximum_Iterations_Exceeded" and lam_x is not None:
            # warm-started from a plan that converged: its feasible continuation is usable
            g = np.array(sol["g"]).ravel()
            ok = bool(max(np.max(pr.lbg - g), np.max(g - pr.ubg), np.max(pr.lbx - w),
                          np.max(w - pr.ubx)) <= _FEASIBLE_TOL)
        ok = ok and bool(np.all(np.isfinite(w)))
        _, i_u, i_s, _ = _layout(3, n_u, N)
        gap_slack = float(np.max(w[i_s + N:], initial=0.0))
        if ok:
            self._guess = (w, np.array(sol["lam_x"]).ravel(), np.array(sol["lam_g"]).ravel())
        else:
            self._guess = None
        U = w[i_u:i_s].reshape(N, n_u)
        return MpcResult(
            command=tuple(float(v) for v in U[0]) if ok else tuple([0.0] * n_u),
            path=w[:i_u].reshape(N + 1, 3), commands=U,
            solve_time_s=dt, iterations=int(stats.get("iter_count", 0)), status=status,
            success=ok, slack=float(np.max(w[i_s:i_s + N], initial=0.0)),
            cost=float(sol["f"]), gap_slack=gap_slack)


def solve_time_benchmark(scene, start, goal, period: float, limits=(0.25, 0.5),
                         robots=("holonomic", "unicycle"), frames: int = 100,
                         options: MpcOptions = MpcOptions()) -> dict:
    """Warm solve times (ms) of the OCP along its own closed loop (exact motion) from
    ``start`` to ``goal`` (``[x m, y m, alpha rad]``) among ``scene``'s objects: per robot,
    the cold first solve, the median, P95 and largest warm solve, and the final position
    error (m)."""
    out = {}
    for robot in robots:
        ctl = MpcController(robot, scene.camera, period, limits, object_circles(scene),
                            options)
        F = step_function(robot, period, 16)
        s = np.array(start, dtype=float)
        times = []
        for _ in range(frames):
            r = ctl.solve(s, goal)
            times.append(1e3 * r.solve_time_s)
            s = np.array(F(s, r.command)).ravel()
        warm = np.array(times[1:])
        out[robot] = {"cold_ms": times[0], "median_ms": float(np.median(warm)),
                      "p95_ms": float(np.percentile(warm, 95)), "max_ms": float(warm.max()),
                      "final_error_m": float(np.hypot(*(s[:2] - np.asarray(goal)[:2])))}
    return out


def _main() -> None:
    """``python -m epiopt.mpc``: the solve times on this machine, from the start of the
    shipped scenario ``mpc_visibility`` (read as a plain TOML file: this layer is below
    :mod:`epiopt.scenario`)."""
    from .scene import load_scene

    data = tables.TomlFiles("scenario", ("data", "scenarios"), ScenarioError).load(
        "mpc_visibility").data
    servo = data["servo"]
    start = [servo["initial"][0], servo["initial"][1], math.radians(servo["initial"][2])]
    goal = [servo["desired"][0], servo["desired"][1], math.radians(servo["desired"][2])]
    scene = load_scene(data["scenario"]["scene"])
    for solver in MPC_SOLVERS:
        options = replace(MpcOptions.from_dict(servo.get("mpc", {})), solver=solver)
        rows = solve_time_benchmark(scene, start, goal, 1.0 / servo["frame_rate_hz"],
                                    options=options)
        for robot, row in rows.items():
            print(f"{solver:10s} {robot:10s} " + ", ".join(
                f"{k} {v:.3g}" for k, v in row.items()))


if __name__ == "__main__":
    _main()
