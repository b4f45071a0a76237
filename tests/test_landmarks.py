"""epiopt.landmarks against exact projections of points and circles."""

import math

import numpy as np
import pytest

from epiopt.errors import DegenerateGeometryError
from epiopt.geometry import PlanarPose
from epiopt.landmarks import column_ray, tangent_circle, triangulate

FU, U0 = 400.0, 160.0


def _camera_coords(pose, point):
    """(lateral x, depth z) of a world point in the camera of ``pose`` (geometry's axes)."""
    dx, dy = point[0] - pose[0], point[1] - pose[1]
    z = dx * math.cos(pose[2]) + dy * math.sin(pose[2])
    x = dx * math.sin(pose[2]) - dy * math.cos(pose[2])
    return x, z


def _column(pose, point):
    x, z = _camera_coords(pose, point)
    return U0 + FU * x / z


def _edges(pose, centre, r):
    """Exact silhouette-edge columns of a circle: the bearings +- asin(r / distance)."""
    x, z = _camera_coords(pose, centre)
    b, h = math.atan2(x, z), math.asin(r / math.hypot(x, z))
    return U0 + FU * math.tan(b - h), U0 + FU * math.tan(b + h)


def test_the_ray_of_a_projected_point_passes_through_it():
    pose = (0.3, -0.2, math.radians(130.0))
    point = (-0.5, 0.4)
    o, d = column_ray(pose, _column(pose, point), U0, FU)
    w = np.array(point) - o
    assert abs(d[0] * w[1] - d[1] * w[0]) < 1e-12 and d @ w > 0


@pytest.mark.parametrize("seed", range(5))
def test_triangulation_recovers_a_point_and_its_depths(seed):
    rng = np.random.default_rng(seed)
    point = rng.uniform(-0.3, 0.3, 2)
    poses = []
    for _ in range(2):
        b = rng.uniform(-math.pi, math.pi)
        c = point + rng.uniform(0.8, 1.5) * np.array([math.cos(b), math.sin(b)])
        poses.append((c[0], c[1], b + math.pi + rng.uniform(-0.2, 0.2)))
    got, z1, z2 = triangulate(poses[0], _column(poses[0], point), PlanarPose(*poses[1]),
                              _column(poses[1], point), U0, FU)
    assert got == pytest.approx(point, abs=1e-9)
    assert (z1, z2) == pytest.approx((_camera_coords(poses[0], point)[1],
                                      _camera_coords(poses[1], point)[1]), abs=1e-9)


def test_parallel_rays_are_refused():
    with pytest.raises(DegenerateGeometryError, match="parallel"):
        triangulate((0, 0, 0.0), U0, (0, 1e-4, 0.0), U0, U0, FU)


@pytest.mark.parametrize("views", [2, 3])
def test_the_tangent_circle_of_exact_silhouette_edges(views):
    centre, r = np.array([0.1, -0.05]), 0.07
    poses = [(1.0, 0.0, math.pi), (0.7, -0.8, math.radians(125.0)), (0.2, 0.9, -1.4)]
    got_c, got_r = tangent_circle([(p, *_edges(p, centre, r)) for p in poses[:views]], U0, FU)
    assert got_c == pytest.approx(centre, abs=1e-9) and got_r == pytest.approx(r, abs=1e-9)


def test_bad_silhouettes_are_refused():
    p = (1.0, 0.0, math.pi)
    with pytest.raises(DegenerateGeometryError, match="two views"):
        tangent_circle([(p, 100.0, 120.0)], U0, FU)
    with pytest.raises(DegenerateGeometryError, match="left of its right"):
        tangent_circle([(p, 120.0, 100.0), (p, 100.0, 120.0)], U0, FU)
