"""Random configurations (epiopt.configurations) against their specification.

References computed here: the meeting point of the two optical axes (a 2x2 linear solve),
the floor and the object distances from the scene's objects, and visibility from dense
samples of the exact contours (not the bounding boxes :meth:`Scene.visibility` uses).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from factories import paper_camera

from epiopt import PlanarPose
from epiopt.configurations import (
    DEFAULT_RANGES,
    ConfigurationRanges,
    accepts,
    general_motion_poses,
    make_configurations,
    mirrored_start,
)
from epiopt.errors import EpioptError
from epiopt.geometry import relative_configuration
from epiopt.scene import paper_poses

R = DEFAULT_RANGES


@pytest.fixture(scope="module")
def general():
    return make_configurations(6, seed=11, camera=paper_camera())


@pytest.fixture(scope="module")
def near():
    return make_configurations(4, seed=12, camera=paper_camera(), placement="centre")


def _axes_meet(a, b) -> np.ndarray:
    """Intersection of the optical axes of poses a and b in the floor plane (x, y)."""
    da = np.array([math.cos(a.alpha), math.sin(a.alpha)])
    db = np.array([math.cos(b.alpha), math.sin(b.alpha)])
    t = np.linalg.solve(np.column_stack([da, -db]), np.array([b.x - a.x, b.y - a.y]))
    assert t[0] > 0 and t[1] > 0  # in front of both cameras
    return np.array([a.x, a.y]) + t[0] * da


def _vertical_semi_axis(obj) -> float:
    return obj.radius if obj.kind == "sphere" else float(obj.semi_axes[2])


def test_seeded_reproducibility(general):
    again, draws = make_configurations(6, seed=11, camera=paper_camera())
    assert draws == general[1]
    assert [c.describe() for c in again] == [c.describe() for c in general[0]]
    other, _ = make_configurations(6, seed=13, camera=paper_camera())
    assert [c.describe() for c in other] != [c.describe() for c in general[0]]
    assert [c.index for c in general[0]] == list(range(6))


@pytest.mark.parametrize("which", ["general", "near"])
def test_every_object_is_visible_in_both_views(which, general, near):
    configs, _ = general if which == "general" else near
    cam = paper_camera()
    for c in configs:
        for pose in (c.actual, c.desired):
            ahead = np.array([math.cos(pose.alpha), math.sin(pose.alpha), 0.0])
            pts = [k.sample(720) for k in c.scene.apparent_contours(pose)]
            for obj, p in zip(c.scene.objects, pts, strict=True):
                # in front of the camera, the whole contour inside the image with the margin
                depth = ahead @ (obj.center - np.array([pose.x, pose.y, 0.0]))
                assert depth > 0.3
                assert np.all(p >= -0.5 + R.margin_px - 1e-6)
                assert np.all(p[:, 0] <= cam.width - 0.5 - R.margin_px + 1e-6)
                assert np.all(p[:, 1] <= cam.height - 0.5 - R.margin_px + 1e-6)
            gap = np.min(np.linalg.norm(pts[0][:, None, :] - pts[1][None, :, :], axis=2))
            assert gap >= R.gap_px - 1e-6


def test_objects_rest_on_one_floor_below_the_cameras(general):
    for c in general[0]:
        bottoms = [o.center[2] - _vertical_semi_axis(o) for o in c.scene.objects]
        assert bottoms[0] == pytest.approx(bottoms[1], abs=1e-12)
        assert R.floor_depth_m[0] <= -bottoms[0] <= R.floor_depth_m[1]
        assert all(o.center[2] + _vertical_semi_axis(o) < 0 for o in c.scene.objects)


def test_view_placement_is_in_front_of_the_desired_camera(general):
    half_fov = math.atan2(0.5 * paper_camera().width, paper_camera().fu)
    for c in general[0]:
        d = c.desired
        for o in c.scene.objects:
            v = o.center[:2] - np.array([d.x, d.y])
            assert R.object_distance_m[0] <= np.hypot(*v) <= R.object_distance_m[1]
            bearing = math.atan2(v[1], v[0]) - d.alpha
            bearing = (bearing + math.pi) % (2 * math.pi) - math.pi
            assert abs(bearing) <= half_fov + 1e-12
        assert [o.name for o in c.scene.objects] == ["rugby", "rugby"]


def test_near_placement_is_within_its_radius_of_where_the_axes_meet(near):
    for c in near[0]:
        meet = _axes_meet(c.actual, c.desired)
        for o in c.scene.objects:
            assert np.hypot(*(o.center[:2] - meet)) <= R.near_radius_m + 1e-9


def test_relative_pose_follows_the_draw(general):
    for c in general[0]:
        a, d = c.actual, c.desired
        assert math.hypot(d.x, d.y) == pytest.approx(c.r_des)
        assert math.hypot(a.x, a.y) == pytest.approx(c.p * c.r_des)
        theta = math.degrees((d.alpha - a.alpha + math.pi) % (2 * math.pi) - math.pi)
        assert theta == pytest.approx(c.theta_deg)
        assert R.theta_abs_deg[0] <= abs(c.theta_deg) <= R.theta_abs_deg[1]
        assert R.p[0] <= c.p <= R.p[1]


def test_symmetric_and_other_object_kinds():
    configs, _ = make_configurations(2, seed=5, camera=paper_camera(), symmetric=True,
                                     kinds=("football", "sphere", "ellipsoid"))
    for c in configs:
        assert c.p == 1.0
        assert math.hypot(c.actual.x, c.actual.y) == pytest.approx(c.r_des)
        assert [o.name for o in c.scene.objects] == ["football", "sphere", "ellipsoid"]
        assert accepts(c.scene, c.actual) and accepts(c.scene, c.desired)
        rec = c.describe()
        assert "radius" in rec["objects"][1] and "semi_axes" in rec["objects"][2]


def test_acceptance_rejects_what_it_should():
    c = make_configurations(1, seed=3, camera=paper_camera())[0][0]
    assert accepts(c.scene, c.desired)
    strict = ConfigurationRanges(min_semi_axis_px=1e4)
    assert not accepts(c.scene, c.desired, strict)
    behind = type(c.desired)(c.desired.x, c.desired.y, c.desired.alpha + math.pi)
    assert not accepts(c.scene, behind)


def test_bad_arguments_are_errors():
    cam = paper_camera()
    with pytest.raises(EpioptError, match="unknown object kind"):
        make_configurations(1, 0, cam, kinds=("cube",))
    with pytest.raises(EpioptError, match="placement"):
        make_configurations(1, 0, cam, placement="floor")
    impossible = ConfigurationRanges(min_semi_axis_px=1e4)
    with pytest.raises(EpioptError, match="accepted"):
        make_configurations(1, 0, cam, ranges=impossible, max_draws_per_config=20)


def test_general_motion_poses():
    poses = general_motion_poses(2.5)
    start, circle = paper_poses()["initial_general"], paper_poses()["initial_circular"]
    assert len(poses) == 25 + 101
    assert (poses[0].x, poses[0].y, poses[0].alpha) == (start.x, start.y, start.alpha)
    # the translation keeps the heading and moves along the optical axis
    for p in poses[:25]:
        v = np.array([p.x - start.x, p.y - start.y])
        assert p.alpha == start.alpha
        assert abs(v[0] * math.sin(start.alpha) - v[1] * math.cos(start.alpha)) < 1e-12
    # the arc: on the 1 m circle, looking at its centre, polar angle from -60 deg to 0
    arc = poses[25:]
    assert (arc[0].x, arc[0].y) == pytest.approx((circle.x, circle.y))
    phis = [math.atan2(p.y, p.x) for p in arc]
    assert np.all(np.diff(phis) > 0) and phis[-1] > math.radians(-0.5)
    for p, phi in zip(arc, phis, strict=True):
        assert math.hypot(p.x, p.y) == pytest.approx(1.0)
        assert math.cos(p.alpha - phi) == pytest.approx(-1.0)
    few = general_motion_poses(2.5, n_frames=6)
    assert len(few) == 6 and few[0] == poses[0] and few[-1] == poses[-1]


# ------------------------------------------------------------
# epiopt.configurations.mirrored_start against the relative configuration of the poses.

@pytest.mark.parametrize("goal, angle", [((0.5, -0.866, 120.0), 60.0),
                                         ((1.0, 0.0, 180.0), 30.0),
                                         ((-0.3, 2.0, 10.0), 45.0)])
def test_mirrored_start_is_on_the_goal_circle_on_the_other_side(goal, angle):
    start = PlanarPose.from_degrees(*mirrored_start(goal, angle))
    desired = PlanarPose.from_degrees(*goal)
    rc = relative_configuration(start, desired)
    assert math.degrees(rc["theta"]) == pytest.approx(-angle, abs=1e-9)
    assert rc["p"] == pytest.approx(1.0, abs=1e-12)
    # the centre o: on the goal's optical axis at the goal's distance from the origin
    r = math.hypot(goal[0], goal[1])
    ox = goal[0] + r * math.cos(math.radians(goal[2]))
    oy = goal[1] + r * math.sin(math.radians(goal[2]))
    assert math.hypot(start.x - ox, start.y - oy) == pytest.approx(r)
    # looking at o
    assert math.cos(start.alpha) * (ox - start.x) + math.sin(start.alpha) * (oy - start.y) \
        == pytest.approx(r)


def test_the_printed_goal_mirrors_the_printed_start():
    x, y, a = mirrored_start()
    # goal at polar angle -60 deg on the unit circle, start at -120 deg: mirrored at 0 deg
    assert (x, y, a % 360.0) == pytest.approx((1.0, 0.0, 180.0), abs=2e-3)
