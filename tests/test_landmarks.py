"""epiopt.landmarks against exact projections of points and circles."""

import math

import numpy as np
import pytest

from epiopt.errors import DegenerateGeometryError
from epiopt.geometry import Camera, PlanarPose
from epiopt.landmarks import (
    column_ray,
    extent_depth,
    locate_object,
    resect,
    tangent_circle,
    triangulate,
)
from epiopt.mpc import vertical_extent
from epiopt.scene import Ellipsoid, Sphere, image_conic

FU, U0 = 400.0, 160.0
CAMERA = Camera(FU, FU, U0, 120.0, 320, 240)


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


def _noisy_fit_error(rng, sigma):
    """Errors and reported std of the goal placed on objects located from noisy extents
    (and depths with a 1 % error)."""
    circles = [(np.array([-1.5, 0.3]), 0.12), (np.array([-1.8, -0.4]), 0.1)]
    a = math.radians(165.0)
    poses = [(2.2 + 0.05 * k * math.cos(a), -0.2 + 0.05 * k * math.sin(a), a)
             for k in range(8)]
    goal = np.array([1.0, 0.0, math.pi])
    centres, distances, columns = [], [], []
    for c, r in circles:
        obj = Sphere([c[0], c[1], -0.3], r)
        views = [(p, np.array(image_conic(CAMERA, PlanarPose(*p), obj).bbox())
                  + rng.normal(0, sigma, 4)) for p in poses]
        cc, C, _, _, _ = locate_object(views, U0, 120.0, FU, FU, sigma)
        centres.append((cc, C))
        d = float((c - goal[:2]) @ [math.cos(goal[2]), math.sin(goal[2])])
        distances.append((d * (1 + rng.normal(0, 0.01)), 0.01 * d))
        columns.append(np.array(_edges(goal, c, r)) + rng.normal(0, sigma, 2))
    g, cov = resect(centres, columns, distances, U0, FU, sigma)
    e = np.array([g[0] - goal[0], g[1] - goal[1], math.remainder(g[2] - goal[2], 2 * math.pi)])
    return e, np.sqrt(np.diag(cov))


def test_a_view_placed_on_known_objects():
    """Exact centres, edges and depths: the pose itself; from noisy edges: errors
    within a few of the reported standard deviations."""
    circles = [(np.array([-1.5, 0.3]), 0.12), (np.array([-1.8, -0.4]), 0.1)]
    goal = np.array([1.0, 0.2, math.radians(-175.0)])
    centres = [(c, 1e-6 * np.eye(2)) for c, _ in circles]
    columns = [_edges(goal, c, r) for c, r in circles]
    axis = np.array([math.cos(goal[2]), math.sin(goal[2])])
    distances = [(float((c - goal[:2]) @ axis), 1e-4) for c, _ in circles]
    g, cov = resect(centres, columns, distances, U0, FU, 0.01)
    assert g[:2] == pytest.approx(goal[:2], abs=1e-4)
    assert math.remainder(g[2] - goal[2], 2 * math.pi) == pytest.approx(0.0, abs=1e-4)
    rng = np.random.default_rng(4)
    z = np.array([np.abs(e / s) for e, s in (_noisy_fit_error(rng, 0.2) for _ in range(40))])
    assert np.median(z) < 1.5 and np.max(z) < 5.0


def test_placing_a_view_needs_two_objects():
    with pytest.raises(DegenerateGeometryError, match="two objects"):
        resect([(np.zeros(2), np.eye(2))], [(150.0, 170.0)], [(1.0, 0.1)], U0, FU, 0.2)



def _views_along_a_line(obj, start, heading_deg, n=10, step=0.04):
    """Exact silhouette extents (the image conic's bounding box) from poses on one line
    along the optical axis."""
    a = math.radians(heading_deg)
    poses = [(start[0] + k * step * math.cos(a), start[1] + k * step * math.sin(a), a)
             for k in range(n)]
    out = []
    for p in poses:
        u_min, u_max, v_min, v_max = image_conic(CAMERA, PlanarPose(*p), obj).bbox()
        out.append((p, [u_min, u_max, v_min, v_max]))
    return out


@pytest.mark.parametrize("obj", [
    Sphere([-0.75, 0.27, -0.33], 0.09),
    Ellipsoid([-0.62, 0.50, -0.335], [0.14, 0.085, 0.085], yaw=-0.87)])
def test_an_upright_body_located_from_views_along_the_line_of_sight(obj):
    """The default scene's sphere and football, seen from 0.36 m of motion towards them
    (no parallax to speak of): the rows' growth gives the depth. The football's column
    edges shift with the direction of view; the tangent circle alone (tangent_circle) puts
    its centre centimetres off, locate_object within a few millimetres."""
    views = _views_along_a_line(obj, (2.0, 0.0), 172.0)
    c, cov, r, a, cz = locate_object(views, U0, 120.0, FU, FU, 0.1)
    true = np.asarray(obj.center, dtype=float)
    sphere = isinstance(obj, Sphere)
    assert np.hypot(*(c - true[:2])) < (1e-6 if sphere else 0.006)
    assert cz == pytest.approx(true[2], abs=1e-6 if sphere else 2e-3)
    assert a == pytest.approx(obj.radius if sphere else obj.semi_axes[2],
                              abs=1e-6 if sphere else 2e-3)
    assert np.all(np.linalg.eigvalsh(cov) > 0)
    if not sphere:
        circle, _ = tangent_circle([(p, e[0], e[1]) for p, e in views], U0, FU)
        assert np.hypot(*(circle - true[:2])) > 0.02


def test_extent_depth_inverts_vertical_extent():
    rng = np.random.default_rng(7)
    for _ in range(20):
        depth, r = rng.uniform(0.8, 3.0), rng.uniform(0.05, 0.15)
        vt = rng.uniform(100.0, 140.0)
        vb = vt + rng.uniform(10.0, 60.0)
        try:
            _, a = vertical_extent(depth, r, vt, vb, 120.0, FU)
        except DegenerateGeometryError:
            continue
        assert extent_depth(a, r, vt, vb, 120.0, FU) == pytest.approx(depth, rel=1e-9)
    with pytest.raises(DegenerateGeometryError, match="no depth"):
        extent_depth(0.1, 0.1, 130.0, 120.0, 120.0, FU)
