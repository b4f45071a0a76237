"""The two-view pipeline (epiopt.pipeline) against references computed here.

References: the back-projected ray of an exact contour point is tangent to its quadric
(the definition of the apparent contour, computed from the object's centre, axes and yaw
and the camera frame of epiopt.geometry, without the package's projection); the exact
conics for rendered-and-extracted contours (agreement between methods); the objects'
left-to-right order set up in the scene; the noise draws of numpy's Generator.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from factories import circular_initial_pose, desired_pose, general_initial_pose, paper_camera

from epiopt import PlanarPose, pipeline
from epiopt.errors import ContourError, EpioptError, SceneError
from epiopt.geometry import circular_pose
from epiopt.pipeline import (
    NoContourError,
    ReferenceContours,
    exact_points,
    fit_splines,
    image_contours,
    match_images,
    perturb_points,
    two_view_contours,
    two_view_splines,
    view_margins,
)
from epiopt.scene import Scene, Sphere, default_scene, paper_poses


def _ray_directions(camera, pose, uv):
    """World directions of the rays through pixels ``uv`` (camera x right, y down, z ahead)."""
    a = pose.alpha
    right = np.array([math.sin(a), -math.cos(a), 0.0])
    down = np.array([0.0, 0.0, -1.0])
    ahead = np.array([math.cos(a), math.sin(a), 0.0])
    x = (uv[:, 0] - camera.u0) / camera.fu
    y = (uv[:, 1] - camera.v0) / camera.fv
    return np.outer(x, right) + np.outer(y, down) + ahead


def _ray_distance_in_unit_frame(obj, origin, dirs):
    """Distance of each ray from the centre in the frame where ``obj`` is the unit sphere."""
    axes = np.full(3, obj.radius) if obj.kind == "sphere" else np.asarray(obj.semi_axes)
    yaw = 0.0 if obj.kind == "sphere" else obj.yaw
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # object axes in the world
    o = (rot.T @ (origin - obj.center)) / axes
    d = (dirs @ rot) / axes
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.linalg.norm(o - (d @ o)[:, None] * d, axis=1)


@pytest.mark.parametrize("pose", [desired_pose(), circular_initial_pose(),
                                  general_initial_pose()], ids=["desired", "circular", "general"])
def test_exact_points_are_on_the_apparent_contour_in_object_order(pose):
    scene = default_scene()
    pts = exact_points(scene, pose, 300)
    assert len(pts) == len(scene.objects)
    origin = np.array([pose.x, pose.y, 0.0])
    for obj, p in zip(scene.objects, pts, strict=True):
        assert p.shape == (300, 2)
        # tangent rays: at distance 1 from the centre of the unit-sphere frame
        dist = _ray_distance_in_unit_frame(obj, origin, _ray_directions(scene.camera, pose, p))
        np.testing.assert_allclose(dist, 1.0, atol=1e-9)


def test_exact_points_check_visibility():
    scene = default_scene()
    away = PlanarPose(1.0, 0.0, 0.0)  # looking away from the objects
    with pytest.raises(SceneError):
        exact_points(scene, away, check_visible=True)


@pytest.mark.parametrize("pose", [desired_pose(), circular_initial_pose()],
                         ids=["desired", "circular"])
def test_rendered_contours_are_within_0p05_px_rms_of_the_exact_conics(pose):
    scene = default_scene()
    image, found = image_contours(scene, pose, render_options={"supersample": 4})
    assert image.shape == (scene.camera.height, scene.camera.width)
    assert len(found) == len(scene.objects)
    conics = scene.apparent_contours(pose)
    for c in found:
        d = np.min([k.distance(c) for k in conics], axis=0)
        assert math.sqrt(np.mean(d * d)) < 0.05


def _left_right_scene(reverse: bool = False) -> Scene:
    """Two spheres, object 0 on the left of both views below unless ``reverse``."""
    objs = [Sphere([-0.7, -0.25, -0.33], 0.09, name="left"),
            Sphere([-0.7, 0.25, -0.33], 0.11, name="right")]
    return Scene(paper_camera(), tuple(reversed(objs)) if reverse else tuple(objs))


POSE_A = circular_pose(math.radians(-20.0))


def test_match_images_returns_the_pairs_in_object_order():
    from epiopt.rendering import render

    scene = _left_right_scene()
    pd = desired_pose()
    for pose in (POSE_A, pd):  # the set-up: object 0 is on the left in both views
        u = [c.center[0] for c in scene.apparent_contours(pose)]
        assert u[0] < u[1] - 20
    pa_, pd_, info = match_images(render(scene, POSE_A), render(scene, pd))
    assert info["contours_found"] == [2, 2] and info["pairs"] == [[0, 0], [1, 1]]
    for pose, pts in ((POSE_A, pa_), (pd, pd_)):
        centres = [c.center for c in scene.apparent_contours(pose)]
        for k, p in enumerate(pts):
            assert np.linalg.norm(np.mean(p, axis=0) - centres[k]) < 1.0


def test_scene_order_follows_the_objects_not_the_image():
    scene = _left_right_scene(reverse=True)  # object 0 is the right one
    by_rule = two_view_contours(scene, POSE_A, desired_pose(), "image")
    by_scene = two_view_contours(scene, POSE_A, desired_pose(), "image", order="scene")
    assert by_scene.info["owners"] == [[1, 0], [1, 0]] and by_scene.info["rule_agrees"]
    for pose, pts_rule, pts_scene in ((POSE_A, by_rule.points_a, by_scene.points_a),
                                      (desired_pose(), by_rule.points_d, by_scene.points_d)):
        centres = [c.center for c in scene.apparent_contours(pose)]
        for k in range(2):
            assert np.linalg.norm(np.mean(pts_scene[k], axis=0) - centres[k]) < 1.0
            # the rule pairs left to right: reversed against the scene here
            assert np.linalg.norm(np.mean(pts_rule[k], axis=0) - centres[1 - k]) < 1.0


def test_extraction_errors_name_the_image():
    from epiopt.rendering import render

    scene = _left_right_scene()
    good = render(scene, desired_pose())
    blank = np.full_like(good, 0.2)
    with pytest.raises(ContourError, match=r"^desired image: .*uniform"):
        match_images(good, blank)
    with pytest.raises(ContourError, match=r"^actual image: .*uniform"):
        match_images(blank, good)


def test_no_contour_error_names_the_view(monkeypatch):
    from epiopt.rendering import render

    good = render(_left_right_scene(), desired_pose())
    calls = []

    def extract(image, **kw):  # the real extractor raises instead of returning nothing
        calls.append(image)
        return [] if len(calls) == 2 else [np.zeros((5, 2))]

    monkeypatch.setattr(pipeline, "extract_contours", extract)
    with pytest.raises(NoContourError, match="no object contour found in the desired image") \
            as info:
        match_images(good, good)
    assert info.value.view == "desired" and isinstance(info.value, ContourError)


def test_scene_order_error_names_the_view():
    scene = _left_right_scene()
    # from this pose only one object is in the image
    pose = PlanarPose(0.3, -0.25, math.pi)
    with pytest.raises(ContourError, match=r"^actual image: "):
        two_view_contours(scene, pose, desired_pose(), "image", order="scene")


def test_fit_errors_name_the_view_and_the_contour():
    good = exact_points(default_scene(), desired_pose(), 64)
    with pytest.raises(ContourError, match=r"^contour 1 of the desired view: "):
        fit_splines([good[0], np.zeros((3, 2))], view="desired")
    assert [s.n_ctrl for s in fit_splines(good, n_ctrl=12)] == [12, 12]


def test_bad_source_and_order_are_errors():
    scene = default_scene()
    with pytest.raises(EpioptError, match="source"):
        two_view_contours(scene, POSE_A, desired_pose(), "photo")
    with pytest.raises(EpioptError, match="order"):
        two_view_contours(scene, POSE_A, desired_pose(), "image", order="size")


def test_point_noise_is_drawn_actual_view_first():
    scene = default_scene()
    views = two_view_contours(scene, POSE_A, desired_pose(), "exact", n_samples=100)
    out = views.fit(16, noise_px=0.3, rng=np.random.default_rng(4))
    gen = np.random.default_rng(4)
    want = [p + gen.normal(0.0, 0.3, p.shape) for p in views.points_a + views.points_d]
    for got, ref in zip(out.points_a + out.points_d, want, strict=True):
        np.testing.assert_array_equal(got, ref)
    assert out.info["points"] == [[100, 100], [100, 100]]
    assert out.info["n_ctrl"] == [[16, 16], [16, 16]] and out.info["exact_samples"] == 100
    # no noise: no random number drawn, points unchanged
    gen = np.random.default_rng(1)
    same = perturb_points(views.points_a, 0.0, gen)
    assert all(np.array_equal(a, b) for a, b in zip(same, views.points_a, strict=True))
    assert gen.random() == np.random.default_rng(1).random()


def test_two_view_splines_give_the_true_epipoles():
    from epiopt.estimation import EpipoleEstimator
    from epiopt.geometry import inverse_displacements

    scene = default_scene()
    pa = PlanarPose(1.35, -1.1, math.radians(145.0))  # both epipoles finite
    pd = desired_pose()
    views = two_view_splines(scene, pa, pd, "exact", n_ctrl=32)
    assert views.images is None and len(views.splines_a) == len(views.splines_d) == 2
    res = EpipoleEstimator(2).solve(views.splines_a, views.splines_d,
                                    scene.camera.principal_point)
    ra, rd = inverse_displacements(scene.camera, pa, pd)
    fu = scene.camera.fu
    for rho, true in ((res.rho_a, ra), (res.rho_d, rd)):
        d = abs(math.atan2(1.0, fu * rho) - math.atan2(1.0, fu * true)) % math.pi
        assert math.degrees(min(d, math.pi - d)) < 0.05


@pytest.mark.parametrize("source", ["exact", "image"])
def test_reference_contours_pair_each_frame_with_the_desired_view(source):
    scene = _left_right_scene()
    ref = ReferenceContours(scene, desired_pose(), source=source, n_ctrl=16)
    assert len(ref.splines_d) == 2
    for pose in (POSE_A, circular_pose(math.radians(10.0))):
        splines = ref.splines(pose)
        centres = [c.center for c in scene.apparent_contours(pose)]
        for k, sp in enumerate(splines):
            assert sp.n_ctrl == 16
            assert np.linalg.norm(sp.centroid() - centres[k]) < 1.0
    with pytest.raises(SceneError):
        ref.splines(PlanarPose(1.0, 0.0, 0.0))  # looking away


def test_reference_contours_desired_view_must_be_usable():
    with pytest.raises(SceneError):
        ReferenceContours(default_scene(), PlanarPose(1.0, 0.0, 0.0), source="image")
    with pytest.raises(EpioptError, match="source"):
        ReferenceContours(default_scene(), desired_pose(), source="photo")


# ------------------------------------------------------------
# epiopt.pipeline.view_margins, against distances of sampled exact contours to the border.

def sampled_margins(scene, pose, n=4000):
    """Border distance and gap from dense samples of the exact conics (pixels)."""
    cam = scene.camera
    pts = [c.sample(n) for c in scene.apparent_contours(pose)]
    border = min(float(np.min(np.minimum.reduce([p[:, 0] + 0.5, cam.width - 0.5 - p[:, 0],
                                                  p[:, 1] + 0.5, cam.height - 0.5 - p[:, 1]])))
                 for p in pts)
    gap = float(np.min(np.linalg.norm(pts[0][:, None] - pts[1][None], axis=-1)))
    return border, gap


def test_margins_and_gaps_of_the_default_scene():
    scene = default_scene()
    poses = [paper_poses()["desired"], paper_poses()["initial_circular"]]
    m = view_margins(scene, poses)
    assert m["ok"] == [True, True]
    for k, pose in enumerate(poses):
        border, gap = sampled_margins(scene, pose)
        assert m["margin_px"][k] == pytest.approx(border, abs=0.05)
        assert m["gap_px"][k] == pytest.approx(gap, abs=0.5)
        assert m["margin_px"][k] > 0 and m["gap_px"][k] > 0


def test_an_object_leaving_the_image_has_a_negative_margin():
    scene = default_scene()
    d = paper_poses()["desired"]
    turned = PlanarPose(d.x, d.y, d.alpha + math.radians(25.0))
    m = view_margins(scene, [turned])
    assert m["ok"] == [False] and m["margin_px"][0] < 0


def test_extraction_errors_are_sub_pixel_and_failures_are_reported():
    from epiopt.pipeline import extraction_errors

    scene = default_scene()
    pose = paper_poses()["initial_circular"]
    fine = extraction_errors(scene, [pose])
    coarse = extraction_errors(scene, [pose], extract_options={"subpixel": False})
    assert fine["failures"] == [] and fine["n_contours"] == 2
    assert fine["points_rms"] < 0.02 and fine["spline_max"] < 0.1
    assert fine["points_rms"] <= fine["points_max"] and fine["spline_max_median"] <= \
        fine["spline_max"]
    assert coarse["points_rms"] > 5 * fine["points_rms"]  # pixel chains are coarser
    d = paper_poses()["desired"]
    half_out = PlanarPose(d.x, d.y, d.alpha + math.radians(25.0))
    failed = extraction_errors(scene, [half_out])
    assert set(failed) == {"failures"} and len(failed["failures"]) == 1
