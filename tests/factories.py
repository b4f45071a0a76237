"""Shared scene and pose factories for the tests (import with ``from factories import ...``).

Small functions returning :class:`epiopt.scene.Scene` objects and pose pairs, so that every
test module uses the same geometry. The paper's poses and shipped scenes come from the
package (:func:`epiopt.scene.paper_poses`, :func:`epiopt.scene.default_scene`), which the
experiments use too.
"""

from __future__ import annotations

import math

import numpy as np

from epiopt.geometry import Camera, PlanarPose, circular_pose
from epiopt.scene import Ellipsoid, Scene, Sphere, default_scene, load_scene, paper_poses

__all__ = [
    "camera_toml",
    "circle_poses",
    "circular_scene",
    "desired_pose",
    "ellipsoid_scene",
    "general_initial_pose",
    "circular_initial_pose",
    "one_sphere_scene",
    "paper_camera",
    "paper_pose_pairs",
    "paper_scene",
    "random_pose_pairs",
    "translation_poses",
    "two_object_scene",
]


def paper_camera() -> Camera:
    """The 320x240 camera with principal point (160, 120) px and fu = fv = 400 px."""
    return Camera(400.0, 400.0, 160.0, 120.0, 320, 240)


def camera_toml(camera: Camera | None = None) -> str:
    """The ``[camera]`` table of a scene file for ``camera`` (:func:`paper_camera` if None).

    One ``key = value`` line per field, floats written as Python writes them
    (``fu = 400.0``), so that tests can edit a line by its text.
    """
    camera = camera or paper_camera()
    keys = ("fu", "fv", "u0", "v0", "width", "height")
    return "[camera]\n" + "".join(f"{k} = {getattr(camera, k)!r}\n" for k in keys)


def paper_scene() -> Scene:
    """The default scene: football and sphere of the paper's general-motion experiment."""
    return default_scene()


def circular_scene() -> Scene:
    """The football alone (the paper's circular experiment, Fig. 16)."""
    return load_scene("circular")


def two_object_scene() -> Scene:
    """Alias of :func:`paper_scene` (two objects: enough for the asymmetric estimator)."""
    return default_scene()


def one_sphere_scene(center=(-0.7, 0.4, -0.3), radius=0.1) -> Scene:
    """A single sphere below the camera, on the far side of the paper's circle."""
    return Scene(paper_camera(), (Sphere(center, radius, name="ball"),))


def ellipsoid_scene(center=(-0.7, 0.4, -0.3), semi_axes=(0.14, 0.085, 0.085),
                    yaw_deg=-30.0) -> Scene:
    """A single yawed ellipsoid below the camera."""
    return Scene(paper_camera(),
                 (Ellipsoid(center, semi_axes, yaw=math.radians(yaw_deg), name="egg"),))


def desired_pose() -> PlanarPose:
    """The paper's desired pose (1, 0, 180 deg)."""
    return paper_poses()["desired"]


def circular_initial_pose() -> PlanarPose:
    """The paper's circular initial pose (0.5, -0.866, 120 deg), polar angle -60 deg."""
    return paper_poses()["initial_circular"]


def general_initial_pose() -> PlanarPose:
    """The paper's general-motion initial pose (1, -1.732, 120 deg)."""
    return paper_poses()["initial_general"]


def circle_poses(n: int = 7, start_deg: float = -60.0, stop_deg: float = 0.0,
                 radius: float = 1.0) -> list[PlanarPose]:
    """Poses on the paper's circle looking at its centre, polar angles start..stop (deg)."""
    return [circular_pose(math.radians(p), radius) for p in np.linspace(start_deg, stop_deg, n)]


def translation_poses(n: int = 5) -> list[PlanarPose]:
    """Poses on the paper's translation from the general initial pose to the circle."""
    a, b = general_initial_pose(), circular_initial_pose()
    return [PlanarPose(a.x + t * (b.x - a.x), a.y + t * (b.y - a.y), a.alpha)
            for t in np.linspace(0.0, 1.0, n)]


def paper_pose_pairs() -> list[tuple[PlanarPose, PlanarPose]]:
    """(actual, desired) pairs along the paper's trajectories, desired = (1, 0, 180 deg).

    Circle poses at polar -60, -45, -30, -15, -5 deg and three translation poses.
    """
    d = desired_pose()
    actual = circle_poses(5, -60.0, -15.0) + [circular_pose(math.radians(-5.0))]
    actual += translation_poses(3)[:2]
    return [(a, d) for a in actual]


def random_pose_pairs(n: int, seed: int = 0, scene: Scene | None = None,
                      ) -> list[tuple[PlanarPose, PlanarPose]]:
    """``n`` seeded (actual, desired) pairs from which every object of ``scene`` is visible.

    The actual camera is on a circle of radius 1 to 2 m about the origin at a polar angle
    in [-60, 0] deg, looking at the origin up to +-5 deg; the desired pose is the paper's.
    Pairs whose views fail :meth:`Scene.visibility` are redrawn.
    """
    scene = scene or default_scene()
    rng = np.random.default_rng(seed)
    d = desired_pose()
    out = []
    for _ in range(200 * n):
        if len(out) == n:
            break
        phi = math.radians(rng.uniform(-60.0, -3.0))
        r = rng.uniform(1.0, 2.0)
        dalpha = math.radians(rng.uniform(-5.0, 5.0))
        a = PlanarPose(r * math.cos(phi), r * math.sin(phi), phi + math.pi + dalpha)
        if scene.visibility(a, margin=3.0).ok:
            out.append((a, d))
    if len(out) < n:  # pragma: no cover - the default scene always gives enough
        raise RuntimeError(f"could only draw {len(out)} visible pose pairs")
    return out
