"""The MPC's objects located from the images (epiopt.mpc.ImageObjects) and their edges
(epiopt.measurement: details["edges"]), against the projected sphere's closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from epiopt.errors import DegenerateGeometryError
from epiopt.geometry import PlanarPose
from epiopt.measurement import ContourMeasurement, ImageMeasurement, silhouette_edges
from epiopt.mpc import ImageObjects, vertical_extent
from epiopt.scenario import load_scenario
from epiopt.scene import Scene, Sphere, load_scene
from epiopt.servo_study import border_distance_px
from epiopt.simulation import simulate

CENTRE = np.array([-0.7, 0.3, -0.33])
RADIUS = 0.09
OTHER = np.array([-0.75, -0.1, -0.36])  # a second sphere: the estimator needs two objects
OTHER_RADIUS = 0.06
SPHERES = ((CENTRE, RADIUS), (OTHER, OTHER_RADIUS))
DESIRED = PlanarPose(1.0, 0.0, math.pi)
CURRENT = PlanarPose(1.3, -0.8, math.radians(150.0))


def _sphere_scene() -> Scene:
    return Scene(load_scene("default").camera, tuple(Sphere(c, r) for c, r in SPHERES))


def _closed_form_edges(camera, pose: PlanarPose, centre, radius) -> list[float]:
    """The sphere's extreme columns and rows: the planes through the camera centre that
    contain the image's vertical (horizontal) axis and touch the sphere, i.e. the tangents
    from the origin to a circle of the same radius in the camera's x-z (y-z) plane."""
    d = np.asarray(centre, dtype=float) - np.array([pose.x, pose.y, 0.0])
    zc = np.array([math.cos(pose.alpha), math.sin(pose.alpha), 0.0])
    xc = np.array([math.sin(pose.alpha), -math.cos(pose.alpha), 0.0])
    X, Y, Z = d @ xc, -d[2], d @ zc  # image right, image down (the camera at Z = 0), ahead
    out = []
    for lateral, f, c0 in ((X, camera.fu, camera.u0), (Y, camera.fv, camera.v0)):
        mid, half = math.atan2(lateral, Z), math.asin(radius / math.hypot(lateral, Z))
        out += [c0 + f * math.tan(mid - half), c0 + f * math.tan(mid + half)]
    return out


def test_edges_of_exact_contours_are_the_projected_sphere_closed_form():
    scene = _sphere_scene()
    model = ContourMeasurement(scene, DESIRED)
    meas = model.measure(CURRENT)
    assert meas.success, meas.reason
    for j, (c, r) in enumerate(SPHERES):
        np.testing.assert_allclose(model.desired_edges[j],
                                   _closed_form_edges(scene.camera, DESIRED, c, r),
                                   atol=1e-7, rtol=0)
        np.testing.assert_allclose(meas.details["edges"][j],
                                   _closed_form_edges(scene.camera, CURRENT, c, r),
                                   atol=1e-7, rtol=0)


def test_edges_of_rendered_images_are_within_a_fraction_of_a_pixel():
    scene = _sphere_scene()
    model = ImageMeasurement(scene, DESIRED)
    meas = model.measure(CURRENT)
    assert meas.success, meas.reason
    # the desired image's contours are ordered left to right, and every view's as them
    order = np.argsort([_closed_form_edges(scene.camera, DESIRED, c, r)[0] for c, r in SPHERES])
    for pose, edges in ((DESIRED, model.desired_edges), (CURRENT, meas.details["edges"])):
        want = [_closed_form_edges(scene.camera, pose, *SPHERES[j]) for j in order]
        np.testing.assert_allclose(edges, want, atol=0.3, rtol=0)


def test_edges_of_contour_points_are_their_extremes():
    pts = np.array([[3.0, 7.0], [5.5, 2.0], [1.25, 4.0], [4.0, 9.5]])
    assert silhouette_edges([pts]) == [[1.25, 5.5, 2.0, 9.5]]


def test_vertical_extent_of_a_sphere_is_its_height_and_radius():
    cam = load_scene("default").camera
    for pose in (DESIRED, CURRENT):
        e = _closed_form_edges(cam, pose, CENTRE, RADIUS)
        depth = (CENTRE[0] - pose.x) * math.cos(pose.alpha) + \
            (CENTRE[1] - pose.y) * math.sin(pose.alpha)
        cz, a = vertical_extent(depth, RADIUS, e[2], e[3], cam.v0, cam.fv)
        assert cz == pytest.approx(CENTRE[2], abs=1e-9)
        assert a == pytest.approx(RADIUS, abs=1e-9)
    with pytest.raises(DegenerateGeometryError):
        vertical_extent(-1.0, RADIUS, 100.0, 140.0, cam.v0, cam.fv)


def test_estimated_circle_of_a_sphere_from_the_desired_and_a_current_view():
    scene = _sphere_scene()
    model = ContourMeasurement(scene, DESIRED)
    objects = ImageObjects(model.desired_edges, model.principal_point,
                           (scene.camera.fu, scene.camera.fv))
    goal = [DESIRED.x, DESIRED.y, DESIRED.alpha]
    assert objects.update(goal) is None  # the desired view alone: no model
    assert objects.add_view([CURRENT.x, CURRENT.y, CURRENT.alpha],
                            model.measure(CURRENT).details["edges"])
    rows = objects.update(goal)
    for row, (c, r) in zip(rows, SPHERES, strict=True):
        np.testing.assert_allclose(row[:3], c, atol=1e-6, rtol=0)
        # the shape matrix diag(r^2, r^2, a^2) of the sphere itself
        np.testing.assert_allclose(np.sqrt(row[[3, 5, 8]]), r, atol=1e-6, rtol=0)
        np.testing.assert_allclose(row[[4, 6, 7]], 0.0, atol=0)


def test_views_without_baseline_or_of_another_shape_are_not_kept():
    objects = ImageObjects([[100.0, 120.0, 110.0, 130.0]], (160.0, 120.0), (400.0, 400.0))
    assert objects.add_view([0.0, 0.0, 0.0], [[90.0, 110.0, 110.0, 130.0]])
    assert not objects.add_view([0.005, 0.0, 0.0], [[90.0, 110.0, 110.0, 130.0]])
    assert not objects.add_view([1.0, 0.0, 0.0], [[90.0, 110.0, 110.0]])  # wrong shape
    assert len(objects.views) == 1


def test_an_image_measurement_mpc_run_uses_the_estimated_objects_and_keeps_them_in_view():
    sc = load_scenario("mpc_visibility")
    # the MPC to the end (final_cue = "goal"): the image moments' final approach, the
    # default with images, would take over the last frames
    res = simulate(sc, measurement="image", duration_s=16.0, stop_on_converged=False,
                   final_cue="goal")
    flags = [e for e in res.events if e["kind"] == "mpc_objects"]
    assert len(flags) == 1 and flags[0]["message"].startswith("estimated"), res.events
    # estimated objects: a wider margin than the scene's 0.5 deg (MpcOptions
    # .located_margin_deg, 2 deg), but at most half the goal's own border distance
    far, near = (float(v) for v in flags[0]["message"].split("with a margin of ")[1]
                 .replace(" deg,", "").split()[:2])
    goal_px = border_distance_px(sc.scene, sc.params.desired)
    assert far == 3.0
    assert 0.5 <= near <= min(2.0, 0.5 * math.degrees(math.atan(goal_px / 400.0))) + 0.01
    solved = [f for f in res.frames if f.mpc_status not in ("not_used", "mpc_failed")]
    assert len(solved) >= 20, [f.mpc_status for f in res.frames]
    assert res.stop_kind.ended_normally, res.reason
    for pose in res.poses:
        assert sc.scene.visibility(PlanarPose(*pose)).ok, pose


def test_an_ideal_mpc_run_uses_the_scene_objects():
    res = simulate(load_scenario("mpc_visibility"), duration_s=2.0)
    flags = [e for e in res.events if e["kind"] == "mpc_objects"]
    assert len(flags) == 1 and flags[0]["message"].startswith("scene"), res.events


def test_the_circle_of_an_ellipsoid_reaches_every_edge_seen_from_the_frames():
    scene = load_scene("default")  # the football (an ellipsoid) and the sphere
    model = ContourMeasurement(scene, DESIRED)
    objects = ImageObjects(model.desired_edges, model.principal_point,
                           (scene.camera.fu, scene.camera.fv))
    centroid = np.mean([o.center[:2] for o in scene.objects], axis=0)
    poses = [PlanarPose(x, y, math.atan2(centroid[1] - y, centroid[0] - x))
             for x, y in ((1.3, -0.5), (1.5, 0.3), (1.1, -0.2))]  # facing the objects
    seen = []
    for pose in poses:
        meas = model.measure(pose)
        assert meas.success, meas.reason
        assert objects.add_view([pose.x, pose.y, pose.alpha], meas.details["edges"])
        seen.append((pose, meas.details["edges"]))
    rows = objects.update([DESIRED.x, DESIRED.y, DESIRED.alpha])
    football = scene.objects[0]
    assert math.hypot(*(rows[0, :2] - football.center[:2])) < 0.02  # the ellipsoid's centre
    for pose, edges in seen:
        for row, e in zip(rows, edges, strict=True):
            u_left, u_right = _closed_form_edges(scene.camera, pose, [row[0], row[1], 0.0],
                                                 math.sqrt(row[3]))[:2]
            assert u_left <= e[0] + 1e-9 and u_right >= e[1] - 1e-9, (pose, row, e)
