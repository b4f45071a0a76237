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

The sets of the trust benchmark (``experiments/bench_trust.py``) are drawn by
:func:`draw_configurations`, one generator per configuration (``default_rng([seed,
i])``, so that a set can be drawn in parallel) and with a draw rejected at its first
unusable object; its object makers give the recipe of :func:`make_configurations`
(:func:`recipe_objects`), objects of random kinds and placements
(:func:`random_kind_objects`, the set 'circle' of :func:`circle_configurations`) and
mirror-symmetric scenes (:func:`mirror_objects`, :func:`mirror_configurations`);
:func:`default_circle_pairs` puts a fixed scene's cameras on the paper's circle.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .errors import EpioptError
from .geometry import Camera, PlanarPose, circular_pose
from .scene import Ellipsoid, Scene, Sphere, default_scene, paper_poses

__all__ = [
    "CIRCLE_RANGES",
    "DEFAULT_CIRCLE_THETA_DEG",
    "DEFAULT_RANGES",
    "MIRROR_SHAPES",
    "OBJECT_KINDS",
    "Configuration",
    "ConfigurationRanges",
    "ObjectMaker",
    "Placement",
    "accepts",
    "circle_configurations",
    "default_circle_pairs",
    "draw_configurations",
    "general_motion_poses",
    "make_configurations",
    "mirror_configurations",
    "mirror_objects",
    "mirrored_start",
    "random_kind_objects",
    "random_object",
    "recipe_objects",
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


def _placement(placement: Placement | str) -> Placement:
    try:
        return Placement(placement)
    except ValueError:
        raise EpioptError(f"placement must be 'view' or 'centre', got {placement!r}") from None


def _kinds(kinds: Sequence[str]) -> tuple[str, ...]:
    kinds = tuple(kinds)
    for kind in kinds:
        if kind not in OBJECT_KINDS:
            raise EpioptError(f"unknown object kind {kind!r}; known: {', '.join(OBJECT_KINDS)}")
    return kinds


class _PoseDraw(NamedTuple):
    """Steps 1-2 of a draw: the relative pose (radians, metres) and the floor depth (m)."""

    theta: float
    p: float
    r_des: float
    phi_d: float
    desired: PlanarPose
    actual: PlanarPose
    floor: float


def _draw_pose(rng, symmetric: bool, r: ConfigurationRanges) -> _PoseDraw:
    """Steps 1-2 of the module docstring (the random numbers in their fixed order)."""
    theta = math.radians(rng.uniform(*r.theta_abs_deg)) * rng.choice((-1.0, 1.0))
    p = 1.0 if symmetric else rng.uniform(*r.p)
    r_des = rng.uniform(*r.r_des_m)
    phi_d = rng.uniform(0.0, 2.0 * math.pi)
    desired = circular_pose(phi_d, r_des)
    actual = circular_pose(phi_d - theta, p * r_des)  # theta = alpha_d - alpha_a
    floor = rng.uniform(*r.floor_depth_m)
    return _PoseDraw(theta, p, r_des, phi_d, desired, actual, floor)


def _place(rng, placement: Placement, desired: PlanarPose, camera: Camera,
           r: ConfigurationRanges) -> tuple[float, float]:
    """Step 3: the horizontal position ``(x, y)`` (metres) of one object."""
    if placement is Placement.CENTRE:  # uniform in the disc about o, the world origin
        rad = r.near_radius_m * math.sqrt(rng.uniform())
        ang = rng.uniform(0.0, 2.0 * math.pi)
        return rad * math.cos(ang), rad * math.sin(ang)
    half_fov = math.atan2(0.5 * camera.width, camera.fu)
    beta = desired.alpha + rng.uniform(-half_fov, half_fov)
    dist = rng.uniform(*r.object_distance_m)
    return desired.x + dist * math.cos(beta), desired.y + dist * math.sin(beta)


def _configuration(index: int, scene: Scene, pose: _PoseDraw) -> Configuration:
    return Configuration(index, scene, pose.actual, pose.desired, math.degrees(pose.theta),
                         pose.p, pose.r_des, math.degrees(pose.phi_d))


def _draw(rng, camera: Camera, symmetric: bool, index: int, kinds: Sequence[str],
          placement: Placement, r: ConfigurationRanges) -> Configuration | None:
    """One draw (steps 1-3); None when step 4 rejects it."""
    pose = _draw_pose(rng, symmetric, r)
    objs = []
    for kind in kinds:
        x, y = _place(rng, placement, pose.desired, camera, r)
        objs.append(random_object(rng, kind, x, y, pose.floor, r))
    scene = Scene(camera, tuple(objs))
    if not (accepts(scene, pose.actual, r) and accepts(scene, pose.desired, r)):
        return None
    return _configuration(index, scene, pose)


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
    placement = _placement(placement)
    kinds = _kinds(kinds)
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


# --------------------------------------------------------------------------- trust sets
#: An object maker of :func:`draw_configurations`: called as
#: ``maker(rng, desired, floor, camera, ranges)`` it yields the objects of one draw one
#: at a time (drawing each one's random numbers only when it is asked for the next).
ObjectMaker = Callable[..., Iterator]

#: The ranges of the trust benchmark's set 'circle': ``|theta|`` in [2, 90] deg.
CIRCLE_RANGES = ConfigurationRanges(theta_abs_deg=(2.0, 90.0))

#: ``|theta|`` (degrees) of the pose pairs of the shipped default scene on its circle.
DEFAULT_CIRCLE_THETA_DEG = (2.0, 60.0)

#: The shapes of :func:`mirror_objects`, each symmetric about a vertical axis or plane.
MIRROR_SHAPES = ("sphere", "upright", "lying-parallel", "lying-perpendicular")


def _seeds(seed, start: int, n: int) -> list[list[int]]:
    base = [int(s) for s in np.atleast_1d(np.asarray(seed, dtype=np.int64))]
    return [[*base, int(i)] for i in range(start, start + n)]


def recipe_objects(kinds: Sequence[str] = ("rugby", "rugby"),
                   placement: Placement | str = Placement.VIEW) -> ObjectMaker:
    """The objects of :func:`make_configurations`: one per entry of ``kinds``, placed by
    ``placement`` (module docstring, step 3), with the same random numbers per object."""
    placement = _placement(placement)
    kinds = _kinds(kinds)

    def make(rng, desired, floor, camera, r):
        for kind in kinds:
            x, y = _place(rng, placement, desired, camera, r)
            yield random_object(rng, kind, x, y, floor, r)
    return make


def random_kind_objects(n_objects: int = 2, kinds: Sequence[str] = tuple(OBJECT_KINDS),
                        placements: Sequence[Placement | str] = tuple(Placement),
                        ) -> ObjectMaker:
    """``n_objects`` objects, each of a kind and a placement drawn uniformly.

    For each object in turn: its kind (uniform over ``kinds``), its placement (uniform
    over ``placements``), its position (step 3) and its size and yaw
    (:func:`random_object`).
    """
    kinds = _kinds(kinds)
    placements = tuple(_placement(p) for p in placements)

    def make(rng, desired, floor, camera, r):
        for _ in range(int(n_objects)):
            kind = kinds[int(rng.integers(len(kinds)))]
            placement = placements[int(rng.integers(len(placements)))]
            x, y = _place(rng, placement, desired, camera, r)
            yield random_object(rng, kind, x, y, floor, r)
    return make


def mirror_objects(placement: Placement | str = Placement.CENTRE,
                   shapes: Sequence[str] = MIRROR_SHAPES) -> ObjectMaker:
    """Two objects whose scene is symmetric about the vertical plane through their centres.

    Both positions are drawn first (step 3, ``placement``); then for each object a
    shape uniform over ``shapes`` (:data:`MIRROR_SHAPES`), each symmetric about that
    plane: ``"sphere"`` (radius in ``sphere_radius_m``); ``"upright"``, a spheroid with a
    vertical axis of revolution (vertical semi-axis in the long range of
    ``football_axes_m``, the two equal horizontal ones in its short range);
    ``"lying-parallel"`` and ``"lying-perpendicular"``, a prolate spheroid lying on the
    floor (``rugby_axes_m``, as the other sets' objects) whose long axis is parallel or
    perpendicular to the line of centres. Objects are named after their shape.
    """
    placement = _placement(placement)
    shapes = tuple(shapes)
    for s in shapes:
        if s not in MIRROR_SHAPES:
            raise EpioptError(f"unknown mirror shape {s!r}; known: {', '.join(MIRROR_SHAPES)}")

    def make(rng, desired, floor, camera, r):
        (x1, y1), (x2, y2) = (_place(rng, placement, desired, camera, r) for _ in range(2))
        line = math.atan2(y2 - y1, x2 - x1)  # direction of the line of centres
        for x, y in ((x1, y1), (x2, y2)):
            shape = shapes[int(rng.integers(len(shapes)))]
            if shape == "sphere":
                radius = rng.uniform(*r.sphere_radius_m)
                yield Sphere([x, y, -floor + radius], radius, name=shape)
            elif shape == "upright":
                c = rng.uniform(*r.football_axes_m[0])
                h = rng.uniform(*r.football_axes_m[1])
                yield Ellipsoid([x, y, -floor + c], [h, h, c], name=shape)
            else:
                a = rng.uniform(*r.rugby_axes_m[0])
                b = rng.uniform(*r.rugby_axes_m[1])
                yaw = line if shape == "lying-parallel" else line + 0.5 * math.pi
                yield Ellipsoid([x, y, -floor + b], [a, b, b], yaw=yaw, name=shape)
    return make


def _usable(obj, camera: Camera, poses, r: ConfigurationRanges) -> bool:
    single = Scene(camera, (obj,))
    return all(accepts(single, pose, r) for pose in poses)


def draw_configurations(n: int, seed, camera: Camera, objects: ObjectMaker, *,
                        symmetric: bool = False, ranges: ConfigurationRanges = DEFAULT_RANGES,
                        start: int = 0, max_draws_per_config: int = 100_000,
                        ) -> tuple[list[Configuration], int]:
    """Configurations ``start .. start + n - 1`` of a seeded set, and the draws they took.

    Configuration ``i`` is the first accepted draw from
    ``numpy.random.default_rng([seed, i])`` (``[*seed, i]`` for a sequence), so any one
    of them can be drawn alone and a set in parallel. A draw is the relative pose and the
    floor (steps 1-2 of the module docstring, ``symmetric``: ``p = 1``) and the objects
    of ``objects`` (:func:`recipe_objects`, :func:`random_kind_objects`,
    :func:`mirror_objects`). It is rejected at its first object that is not usable from
    both poses alone (inside both images with the margin, large enough: :func:`accepts`
    of a one-object scene), before the next object is drawn, and, once every object is
    drawn, when two contours are too close (:func:`accepts` of the scene). The accepted
    configurations have the distribution of :func:`make_configurations`' rejection of
    whole draws (the trials are independent either way); a rejected draw just uses fewer
    random numbers, which matters when most are rejected (three objects about ``o``:
    about 0.06 % accepted).

    Parameters
    ----------
    n : int
        Number of configurations.
    seed : int or sequence of int
        The set's seed (non-negative).
    camera : Camera
        The camera of both views.
    objects : ObjectMaker
        The objects of a draw.
    symmetric : bool
        ``p = 1``.
    ranges : ConfigurationRanges
    start : int
        Index of the first configuration.
    max_draws_per_config : int
        Give up after this many draws of one configuration.

    Returns
    -------
    (list of Configuration, int)
        Their ``index`` is ``i``.

    Raises
    ------
    EpioptError
        when a configuration is not accepted within ``max_draws_per_config`` draws.
    """
    def draw(rng, index):
        pose = _draw_pose(rng, symmetric, ranges)
        objs = []
        for obj in objects(rng, pose.desired, pose.floor, camera, ranges):
            if not _usable(obj, camera, (pose.desired, pose.actual), ranges):
                return None
            objs.append(obj)
        scene = Scene(camera, tuple(objs))
        if accepts(scene, pose.actual, ranges) and accepts(scene, pose.desired, ranges):
            return _configuration(index, scene, pose)
        return None

    return _rejection_sample(seed, start, n, max_draws_per_config, draw,
                             lambda index: f"configuration {index} of seed {seed!r} was not "
                             f"accepted in {max_draws_per_config} draws")


def _rejection_sample(seed, start, n, max_draws, draw, failure):
    """Configuration ``i`` is the first ``draw(rng, i)`` that is not None, with ``rng``
    seeded by ``[seed, i]``; returns the configurations and the number of draws."""
    out: list[Configuration] = []
    total = 0
    for s in _seeds(seed, int(start), int(n)):
        rng = np.random.default_rng(s)
        for _ in range(int(max_draws)):
            total += 1
            c = draw(rng, s[-1])
            if c is not None:
                out.append(c)
                break
        else:
            raise EpioptError(failure(s[-1]))
    return out, total


def circle_configurations(n: int, seed, camera: Camera, *, start: int = 0,
                          ranges: ConfigurationRanges = CIRCLE_RANGES,
                          ) -> tuple[list[Configuration], int]:
    """The random part of the trust benchmark's set 'circle' (:func:`draw_configurations`).

    The paper's circle: both cameras at the same distance from ``o`` (``p = 1``),
    ``|theta|`` uniform in ``ranges.theta_abs_deg`` (:data:`CIRCLE_RANGES`: [2, 90] deg)
    with a random sign; two objects of random kinds and placements
    (:func:`random_kind_objects` over every kind of :data:`OBJECT_KINDS` and both
    placements).
    """
    return draw_configurations(n, seed, camera, random_kind_objects(2), symmetric=True,
                               ranges=ranges, start=start)


def mirror_configurations(n: int, seed, camera: Camera, *, start: int = 0,
                          placement: Placement | str = Placement.CENTRE,
                          ranges: ConfigurationRanges = DEFAULT_RANGES,
                          ) -> tuple[list[Configuration], int]:
    """Mirror-symmetric scenes (:func:`mirror_objects`) from the relative poses of the
    module docstring (:func:`draw_configurations`; ``placement`` of both objects)."""
    return draw_configurations(n, seed, camera, mirror_objects(placement), ranges=ranges,
                               start=start)


def default_circle_pairs(n: int, seed, *, scene: Scene | None = None, start: int = 0,
                         theta_abs_deg: tuple[float, float] = DEFAULT_CIRCLE_THETA_DEG,
                         radius: float = 1.0, ranges: ConfigurationRanges = DEFAULT_RANGES,
                         max_draws_per_config: int = 10_000,
                         ) -> tuple[list[Configuration], int]:
    """Pose pairs of a fixed scene on the paper's circle, and the draws they took.

    The desired camera at polar angle 0 on the circle of ``radius`` about the origin
    (``(1, 0, 180 deg)`` for the 1 m circle, :func:`epiopt.scene.paper_poses`), the actual
    one at polar angle ``-theta`` on it, both looking at the centre (``p = 1``), with
    ``|theta|`` uniform in ``theta_abs_deg`` and a random sign. Pair ``i`` is the first
    draw of ``numpy.random.default_rng([seed, i])`` from which the scene is usable in
    both views (:func:`accepts`): the pairs are uniform over the part of the range where
    every object is in view (for the default scene, ``theta > 0``: from the other side
    of the circle its objects leave the image).

    Parameters
    ----------
    n : int
    seed : int or sequence of int
    scene : Scene, optional
        The shipped default scene when None.
    start : int
        Index of the first pair.
    theta_abs_deg : (float, float)
    radius : float
        Metres.
    ranges : ConfigurationRanges
        Its acceptance fields (margin, gap, semi-axis).
    max_draws_per_config : int

    Raises
    ------
    EpioptError
        when no draw of a pair is usable within ``max_draws_per_config``.
    """
    if scene is None:
        scene = default_scene()
    desired = circular_pose(0.0, radius)
    def draw(rng, index):
        theta = math.radians(rng.uniform(*theta_abs_deg)) * rng.choice((-1.0, 1.0))
        actual = circular_pose(-theta, radius)
        if accepts(scene, actual, ranges) and accepts(scene, desired, ranges):
            return Configuration(index, scene, actual, desired, math.degrees(theta), 1.0,
                                 float(radius), 0.0)
        return None

    return _rejection_sample(seed, start, n, max_draws_per_config, draw,
                             lambda index: f"no pose pair of the scene on the {radius:g} m "
                             f"circle with |theta| in {theta_abs_deg} deg has every object in "
                             f"view ({max_draws_per_config} draws)")
