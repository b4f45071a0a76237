"""Seeded random two-view configurations: objects on a floor and a pair of camera poses.

A *configuration* is a scene (the camera and two or more objects) and a pose pair
(actual, desired). :func:`make_configurations` draws them the way the estimation
benchmark (``experiments/bench_estimation.py``) does, so that a user can test an
estimator on the same kind of geometry::

    from epiopt.configurations import make_configurations
    from epiopt.scene import default_scene

    configs, draws = make_configurations(20, seed=1, camera=default_scene().camera)
    c = configs[0]
    c.scene, c.actual, c.desired      # a Scene and two PlanarPoses
    c.describe()                      # a JSON-ready record

How a configuration is drawn (every range is a field of :class:`ConfigurationRanges`)
    1. The relative pose of Section 3.2 (optical axes meeting at the world origin ``o``,
       in front of both cameras): the desired camera looks at ``o`` from the distance
       ``r_des`` at the viewing direction ``phi_d`` (uniform in [0, 360) deg); the
       actual camera looks at ``o`` from ``r_act = p r_des`` with its optical axis turned
       by ``theta = alpha_d - alpha_a``: ``|theta|`` uniform in ``theta_abs_deg`` with a
       random sign, ``p`` uniform in ``p`` (``p = 1`` for the symmetric configuration of
       Eq. (9), ``symmetric=True``).
    2. A floor ``floor_depth_m`` below the cameras (objects entirely below the camera
       height).
    3. One object per entry of ``kinds`` (:data:`OBJECT_KINDS`), resting on the floor at a
       horizontal position given by the placement (:class:`Placement`):
       ``"view"``: at a bearing uniform in the desired camera's horizontal field of view
       and ``object_distance_m`` from it; ``"centre"``: uniform in the disc of radius
       ``near_radius_m`` about ``o``, the point where both optical axes meet (the
       centre of the servoing's circular motion; the benchmark's set 'near').
    4. The draw is kept only if every object is fully inside both images with a
       ``margin_px`` margin, the contours of any two objects are ``gap_px`` apart (no
       occlusion) and every contour has a semi-minor axis of at least
       ``min_semi_axis_px`` (:func:`accepts`); otherwise it is redrawn. The acceptance
       rate (``len(configs) / draws``) biases the kept ``(theta, p)``, which are recorded.

A deterministic pose sequence, :func:`general_motion_poses`, samples the paper's
general-motion path (Section 6.1.2) at a camera frame rate, for estimates along a
trajectory (warm starts); :func:`mirrored_start` is the paper's Fig. 11 start moved to
the other side of the goal.

The random numbers are drawn from one ``numpy.random.default_rng(seed)`` in a fixed
order, so a seed gives the same configurations on every machine (for a given numpy).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .errors import EpioptError
from .geometry import Camera, PlanarPose, circular_pose
from .scene import Ellipsoid, Scene, Sphere, paper_poses

__all__ = [
    "DEFAULT_RANGES",
    "OBJECT_KINDS",
    "Configuration",
    "ConfigurationRanges",
    "Placement",
    "accepts",
    "general_motion_poses",
    "make_configurations",
    "mirrored_start",
    "random_object",
]


@dataclass(frozen=True)
class ConfigurationRanges:
    """The ranges of a random configuration (uniform distributions between the bounds).

    Attributes
    ----------
    theta_abs_deg : (float, float)
        ``|theta|``, the angle between the optical axes (``alpha_d - alpha_a``), degrees.
    p : (float, float)
        ``r_act / r_des``, the ratio of the distances of the cameras from ``o``.
    r_des_m : (float, float)
        Distance of the desired camera from ``o``, metres.
    floor_depth_m : (float, float)
        Depth of the floor below the camera centres, metres.
    object_distance_m : (float, float)
        Distance of an object from the desired camera (placement ``"view"``), metres.
    near_radius_m : float
        Radius of the disc about ``o`` (placement ``"centre"``), metres.
    football_axes_m : ((float, float), (float, float))
        Long semi-axis and the two equal short ones of a ``"football"``, metres.
    rugby_axes_m : ((float, float), (float, float))
        The same for a ``"rugby"`` ball (longer and thinner), metres.
    sphere_radius_m : (float, float)
        Radius of a ``"sphere"``, metres.
    ellipsoid_axes_m : three (float, float)
        Long, wide and high semi-axes of a tri-axial ``"ellipsoid"``, metres.
    margin_px : float
        Smallest distance of every contour from the image border, pixels.
    gap_px : float
        Smallest distance between the contours of two objects, pixels.
    min_semi_axis_px : float
        Smallest semi-minor axis of every contour, pixels.
    """

    theta_abs_deg: tuple[float, float] = (5.0, 60.0)
    p: tuple[float, float] = (0.6, 1.6)
    r_des_m: tuple[float, float] = (0.8, 1.3)
    floor_depth_m: tuple[float, float] = (0.30, 0.42)
    object_distance_m: tuple[float, float] = (0.8, 3.0)
    near_radius_m: float = 0.5
    football_axes_m: tuple[tuple[float, float], tuple[float, float]] = ((0.10, 0.16),
                                                                         (0.065, 0.10))
    rugby_axes_m: tuple[tuple[float, float], tuple[float, float]] = ((0.12, 0.18),
                                                                      (0.055, 0.09))
    sphere_radius_m: tuple[float, float] = (0.06, 0.11)
    ellipsoid_axes_m: tuple[tuple[float, float], ...] = ((0.10, 0.16), (0.05, 0.09),
                                                         (0.06, 0.10))
    margin_px: float = 3.0
    gap_px: float = 4.0
    min_semi_axis_px: float = 5.0


#: The ranges of the estimation benchmark.
DEFAULT_RANGES = ConfigurationRanges()


class Placement(str, enum.Enum):
    """Where the objects of a configuration are put (see the module docstring, step 3)."""

    VIEW = "view"
    CENTRE = "centre"


@dataclass
class Configuration:
    """One random configuration: a scene and an (actual, desired) pose pair.

    Attributes
    ----------
    index : int
        Position in the list :func:`make_configurations` returned.
    scene : Scene
    actual, desired : PlanarPose
        World frame (metres, radians).
    theta_deg : float
        ``alpha_d - alpha_a``, degrees.
    p : float
        ``r_act / r_des``.
    r_des : float
        Distance of the desired camera from ``o``, metres.
    phi_d_deg : float
        Polar angle of the desired camera about ``o``, degrees.
    """

    index: int
    scene: Scene
    actual: PlanarPose
    desired: PlanarPose
    theta_deg: float
    p: float
    r_des: float
    phi_d_deg: float

    def describe(self) -> dict:
        """A JSON-ready record: the draw, the poses (x, y m; alpha deg) and the objects."""
        objs = []
        for o in self.scene.objects:
            d = {"kind": o.kind, "center": o.center.tolist()}
            if o.kind == "sphere":
                d["radius"] = o.radius
            else:
                d["semi_axes"] = o.semi_axes.tolist()
                d["yaw_deg"] = math.degrees(o.yaw)
            objs.append(d)
        return {"index": self.index, "theta_deg": self.theta_deg, "p": self.p,
                "r_des": self.r_des, "phi_d_deg": self.phi_d_deg,
                "actual": [self.actual.x, self.actual.y, self.actual.alpha_deg],
                "desired": [self.desired.x, self.desired.y, self.desired.alpha_deg],
                "objects": objs}


def accepts(scene: Scene, pose: PlanarPose, ranges: ConfigurationRanges = DEFAULT_RANGES,
            ) -> bool:
    """Whether every object is usable from ``pose`` (step 4 of the module docstring).

    False also for an object behind the camera or straddling its plane.
    """
    try:
        vis = scene.visibility(pose, margin=ranges.margin_px, min_gap=ranges.gap_px)
    except EpioptError:  # behind the camera, straddling its plane
        return False
    return vis.ok and all(min(v.conic.semi_axes) >= ranges.min_semi_axis_px
                          for v in vis.objects)


def _sphere(rng, x, y, floor, r: ConfigurationRanges):
    radius = rng.uniform(*r.sphere_radius_m)
    return Sphere([x, y, -floor + radius], radius, name="sphere")


def _spheroid(name: str, axes_of: Callable[[ConfigurationRanges], tuple]):
    def make(rng, x, y, floor, r: ConfigurationRanges):  # prolate, long axis horizontal
        axes = axes_of(r)
        a = rng.uniform(*axes[0])
        b = rng.uniform(*axes[1])
        return Ellipsoid([x, y, -floor + b], [a, b, b], yaw=rng.uniform(0, math.pi),
                         name=name)
    return make


def _ellipsoid(rng, x, y, floor, r: ConfigurationRanges):  # tri-axial: long, wide, high
    a, b, c = (rng.uniform(*lim) for lim in r.ellipsoid_axes_m)
    return Ellipsoid([x, y, -floor + c], [a, b, c], yaw=rng.uniform(0, math.pi),
                     name="ellipsoid")


#: The object kinds of :func:`random_object`: a random size in the kind's range of
#: :class:`ConfigurationRanges` and a random yaw in [0, pi) (not for spheres).
OBJECT_KINDS: dict[str, Callable] = {
    "sphere": _sphere,
    "football": _spheroid("football", lambda r: r.football_axes_m),
    "rugby": _spheroid("rugby", lambda r: r.rugby_axes_m),
    "ellipsoid": _ellipsoid,
}


def random_object(rng: np.random.Generator, kind: str, x: float, y: float, floor: float,
                  ranges: ConfigurationRanges = DEFAULT_RANGES):
    """One random object of ``kind`` resting on the floor at ``(x, y)``.

    Parameters
    ----------
    rng : numpy Generator
    kind : str
        A key of :data:`OBJECT_KINDS`.
    x, y : float
        Horizontal position of the centre, world frame, metres.
    floor : float
        Depth of the floor below the camera centres (``Z = -floor``), metres.
    ranges : ConfigurationRanges

    Returns
    -------
    Sphere or Ellipsoid
        Named after its kind.
    """
    try:
        make = OBJECT_KINDS[kind]
    except KeyError:
        raise EpioptError(f"unknown object kind {kind!r}; known: "
                          f"{', '.join(OBJECT_KINDS)}") from None
    return make(rng, x, y, floor, ranges)


def _draw(rng, camera: Camera, symmetric: bool, index: int, kinds: Sequence[str],
          placement: Placement, r: ConfigurationRanges) -> Configuration | None:
    """One draw (steps 1-3); None when step 4 rejects it."""
    theta = math.radians(rng.uniform(*r.theta_abs_deg)) * rng.choice((-1.0, 1.0))
    p = 1.0 if symmetric else rng.uniform(*r.p)
    r_des = rng.uniform(*r.r_des_m)
    phi_d = rng.uniform(0.0, 2.0 * math.pi)
    desired = circular_pose(phi_d, r_des)
    actual = circular_pose(phi_d - theta, p * r_des)  # theta = alpha_d - alpha_a
    floor = rng.uniform(*r.floor_depth_m)
    half_fov = math.atan2(0.5 * camera.width, camera.fu)
    objs = []
    for kind in kinds:
        if placement is Placement.CENTRE:  # uniform in the disc about o, the world origin
            rad = r.near_radius_m * math.sqrt(rng.uniform())
            ang = rng.uniform(0.0, 2.0 * math.pi)
            x, y = rad * math.cos(ang), rad * math.sin(ang)
        else:
            beta = desired.alpha + rng.uniform(-half_fov, half_fov)
            dist = rng.uniform(*r.object_distance_m)
            x, y = desired.x + dist * math.cos(beta), desired.y + dist * math.sin(beta)
        objs.append(random_object(rng, kind, x, y, floor, r))
    scene = Scene(camera, tuple(objs))
    if not (accepts(scene, actual, r) and accepts(scene, desired, r)):
        return None
    return Configuration(index, scene, actual, desired, math.degrees(theta), p, r_des,
                         math.degrees(phi_d))


def make_configurations(n: int, seed, camera: Camera, *, symmetric: bool = False,
                        kinds: Sequence[str] = ("rugby", "rugby"),
                        placement: Placement | str = Placement.VIEW,
                        ranges: ConfigurationRanges = DEFAULT_RANGES,
                        max_draws_per_config: int = 5000,
                        ) -> tuple[list[Configuration], int]:
    """``n`` seeded random configurations and the number of draws they took.

    Parameters
    ----------
    n : int
        Number of configurations.
    seed : int or sequence of int
        Seed of ``numpy.random.default_rng``.
    camera : Camera
        The camera of both views.
    symmetric : bool
        ``p = 1`` (the symmetric configuration of Eq. (9)).
    kinds : sequence of str
        One object per entry, keys of :data:`OBJECT_KINDS`; the scene's object order.
    placement : Placement or {"view", "centre"}
        Where the objects are put (module docstring, step 3).
    ranges : ConfigurationRanges
    max_draws_per_config : int
        Give up after ``max_draws_per_config * n`` draws.

    Returns
    -------
    (list of Configuration, int)

    Raises
    ------
    EpioptError
        for an unknown kind or placement, or when too few draws are accepted.
    """
    try:
        placement = Placement(placement)
    except ValueError:
        raise EpioptError(f"placement must be 'view' or 'centre', got {placement!r}") from None
    kinds = tuple(kinds)
    for kind in kinds:
        if kind not in OBJECT_KINDS:
            raise EpioptError(f"unknown object kind {kind!r}; known: {', '.join(OBJECT_KINDS)}")
    rng = np.random.default_rng(seed)
    out: list[Configuration] = []
    draws = 0
    while len(out) < n:
        draws += 1
        if draws > max_draws_per_config * max(n, 1):
            raise EpioptError(f"only {len(out)} of {n} configurations accepted in {draws} "
                              "draws")
        c = _draw(rng, camera, symmetric, len(out), kinds, placement, ranges)
        if c is not None:
            out.append(c)
    return out, draws


# --------------------------------------------------------------------------- paths
def general_motion_poses(frame_rate_hz: float = 2.5, *, translation_s: float = 10.0,
                         arc_s: float = 40.0, arc_tau_s: float = 8.0,
                         n_frames: int | None = None) -> list[PlanarPose]:
    """Camera poses along the paper's general-motion path, one per frame.

    1 m along the optical axis from ``paper_poses()["initial_general"]`` to the 1 m
    circle (``"initial_circular"``) in ``translation_s`` seconds at constant speed, then
    along the circle, looking at its centre, from the polar angle -60 deg towards 0 with
    ``phi(t) = -60 deg exp(-t / arc_tau_s)`` for ``arc_s`` seconds
    (:func:`epiopt.geometry.circular_pose`).

    Parameters
    ----------
    frame_rate_hz : float
        Frames per second.
    translation_s, arc_s, arc_tau_s : float
        Durations and time constant, seconds.
    n_frames : int, optional
        Keep this many frames, evenly spread over the path (all when None).

    Returns
    -------
    list of PlanarPose
    """
    poses = paper_poses()
    a, b = poses["initial_general"], poses["initial_circular"]
    dt = 1.0 / frame_rate_hz
    out = []
    for k in range(int(round(translation_s / dt))):
        t = k * dt / translation_s
        out.append(PlanarPose(a.x + t * (b.x - a.x), a.y + t * (b.y - a.y), a.alpha))
    for k in range(int(round(arc_s / dt)) + 1):
        out.append(circular_pose(math.radians(-60.0) * math.exp(-k * dt / arc_tau_s)))
    if n_frames is not None:
        idx = np.unique(np.linspace(0, len(out) - 1, n_frames).round().astype(int))
        out = [out[i] for i in idx]
    return out


def mirrored_start(goal_deg=(0.5, -0.866, 120.0), angle_deg: float = 60.0) -> list[float]:
    """The start ``angle_deg`` after a goal on its circle: the other side of the goal.

    The circle has the radius ``|c_d|`` of the goal ``goal_deg`` ``[x m, y m, alpha deg]``
    and its centre ``o`` on the goal's optical axis at that distance (for the paper's
    printed goal, the default, ``o`` is the origin to 1e-5 m). The paper's Fig. 11 start
    is ``angle_deg`` before the goal on it; the mirrored start, returned as ``[x m, y m,
    alpha deg]``, is ``angle_deg`` after it, looking at ``o`` (``theta = -angle_deg``).
    """
    x, y, a = goal_deg[0], goal_deg[1], math.radians(goal_deg[2])
    r = math.hypot(x, y)
    ox, oy = x + r * math.cos(a), y + r * math.sin(a)
    phi = a - math.pi + math.radians(angle_deg)  # the goal is at polar angle a - pi about o
    return [ox + r * math.cos(phi), oy + r * math.sin(phi), math.degrees(phi + math.pi)]
