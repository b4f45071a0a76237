"""Scenes, exact apparent contours and scene files.

The exact conics ``inv(P Q* P^T)`` are checked against silhouettes computed here without
quadrics or conics: (1) the contour generator of the ellipsoid (the points where rays
from the camera centre graze the surface, found in the object's unit-sphere frame) and
(2) a brute-force bisection, along image rays, of the boundary between pixels whose
back-projected ray hits the surface and pixels whose ray misses it. The camera matrix of
the reference is built here from the stated convention, not with epiopt.geometry. An
object's outline seen from above (its footprint) is checked against its shadow: a circle
of a sphere's radius, an ellipse written from an ellipsoid's semi-axes and yaw (not from
its shape matrix).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from factories import (
    camera_toml,
    circle_poses,
    circular_initial_pose,
    desired_pose,
    general_initial_pose,
    paper_camera,
    translation_poses,
)

from epiopt import PlanarPose, SceneError
from epiopt.scene import (
    Conic,
    Ellipsoid,
    Scene,
    Sphere,
    default_scene,
    load_scene,
    paper_poses,
    scene_from_dict,
    shipped_scenes,
)

ISSUE_EXAMPLE = "\n" + camera_toml() + """
[[objects]]
kind = "sphere"
center = [0.0, 0.25, -0.35]
radius = 0.12

[[objects]]
kind = "ellipsoid"
center = [-0.1, -0.25, -0.30]
semi_axes = [0.09, 0.09, 0.16]
yaw_deg = 30.0
"""


# ------------------------------------------------------------------ independent references
def reference_camera(camera, pose):
    """K, world->camera rotation and centre, from the convention in geometry's docstring."""
    a = pose.alpha
    R_cw = np.array([[math.sin(a), -math.cos(a), 0.0], [0.0, 0.0, -1.0],
                     [math.cos(a), math.sin(a), 0.0]])
    K = np.array([[camera.fu, 0, camera.u0], [0, camera.fv, camera.v0], [0, 0, 1.0]])
    return K, R_cw, np.array([pose.x, pose.y, 0.0])


def object_frame(center, semi_axes, yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return np.asarray(center, float), R, np.asarray(semi_axes, float)


def contour_generator_pixels(camera, pose, center, semi_axes, yaw, n=90):
    """Image of the points where rays from the camera centre graze the ellipsoid."""
    c, R, a = object_frame(center, semi_axes, yaw)
    K, R_cw, C = reference_camera(camera, pose)
    q = (R.T @ (C - c)) / a  # camera centre in the unit-sphere frame
    d2 = q @ q
    assert d2 > 1.0
    e1 = np.cross(q, [0.0, 0.0, 1.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(q / math.sqrt(d2), e1)
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    rad = math.sqrt(1.0 - 1.0 / d2)
    p = q / d2 + rad * (np.cos(t)[:, None] * e1 + np.sin(t)[:, None] * e2)  # |p| = 1, p.q = 1
    X = c + (R @ (a * p).T).T
    x = (K @ (R_cw @ (X - C).T)).T
    return x[:, :2] / x[:, 2:]


def ray_hits(camera, pose, center, semi_axes, yaw, uv):
    """Discriminant of the ray / unit-sphere intersection for pixel points (>= 0: hit)."""
    c, R, a = object_frame(center, semi_axes, yaw)
    K, R_cw, C = reference_camera(camera, pose)
    rays = np.linalg.solve(K, np.column_stack([uv, np.ones(len(uv))]).T)  # camera frame
    d = ((R.T @ R_cw.T @ rays).T) / a
    o = (R.T @ (C - c)) / a
    b = d @ o
    return b * b - (d * d).sum(1) * (o @ o - 1.0)


def bisected_silhouette(camera, pose, center, semi_axes, yaw, n_rays=48):
    """Silhouette boundary points by bisection along image rays from the projected centre."""
    c, _, _ = object_frame(center, semi_axes, yaw)
    K, R_cw, C = reference_camera(camera, pose)
    xc = K @ (R_cw @ (c - C))
    start = xc[:2] / xc[2]
    ang = np.linspace(0.0, 2 * np.pi, n_rays, endpoint=False)
    dirs = np.column_stack([np.cos(ang), np.sin(ang)])
    lo, hi = np.zeros(n_rays), np.full(n_rays, 2000.0)
    assert np.all(ray_hits(camera, pose, center, semi_axes, yaw, start[None, :]) > 0)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        hit = ray_hits(camera, pose, center, semi_axes, yaw, start + mid[:, None] * dirs) >= 0
        lo, hi = np.where(hit, mid, lo), np.where(hit, hi, mid)
    return start + (0.5 * (lo + hi))[:, None] * dirs


OBJECTS = [
    ("sphere", (-0.7, 0.4, -0.3), (0.1, 0.1, 0.1), 0.0),
    ("ellipsoid", (-0.6128, 0.5142, -0.335), (0.14, 0.085, 0.085), math.radians(-30)),
    ("ellipsoid", (-0.2, 0.3, -0.25), (0.05, 0.2, 0.12), math.radians(70)),
]
POSES = [desired_pose(), circular_initial_pose(), general_initial_pose(),
         PlanarPose(0.3, -1.4, math.radians(95.0))]


def make(kind, center, axes, yaw):
    if kind == "sphere":
        return Sphere(center, axes[0])
    return Ellipsoid(center, axes, yaw=yaw)


@pytest.mark.parametrize("obj", OBJECTS, ids=[f"{o[0]}{i}" for i, o in enumerate(OBJECTS)])
@pytest.mark.parametrize("pose", POSES, ids=["desired", "circ", "general", "other"])
def test_exact_conic_matches_brute_force_silhouette(obj, pose):
    camera = paper_camera()
    scene = Scene(camera, (make(*obj),))
    conic = scene.apparent_contours(pose)[0]
    for pts in (contour_generator_pixels(camera, pose, *obj[1:]),
                bisected_silhouette(camera, pose, *obj[1:])):
        assert np.max(conic.distance(pts)) < 1e-6
    # and the other way round: every sampled conic point is a grazing ray
    samples = conic.sample(64)
    normals = samples - conic.center
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    inner = ray_hits(camera, pose, *obj[1:], samples - 1e-4 * normals)
    outer = ray_hits(camera, pose, *obj[1:], samples + 1e-4 * normals)
    assert np.all(inner > 0) and np.all(outer < 0)


def test_quadric_and_dual_quadric_identities():
    e = Ellipsoid((0.3, -0.2, -0.4), (0.2, 0.1, 0.05), yaw=0.7)
    Q, Qs = e.quadric(), e.dual_quadric()
    prod = Q @ Qs
    np.testing.assert_allclose(prod / prod[0, 0], np.eye(4), atol=1e-12)
    s = Sphere((1.0, 2.0, -0.5), 0.25)
    rng = np.random.default_rng(1)
    X = rng.normal(size=(20, 3))
    Xh = np.column_stack([X, np.ones(20)])
    ref = ((X - s.center) ** 2).sum(1) / 0.25**2 - 1.0
    np.testing.assert_allclose(np.einsum("ij,jk,ik->i", Xh, s.quadric(), Xh), ref, atol=1e-12)


def test_conic_methods_against_dense_sampling():
    # an ellipse given by centre, axes and angle, written as a conic matrix here
    u0, v0, a, b, th = 150.0, 100.0, 40.0, 15.0, 0.6
    c, s = math.cos(th), math.sin(th)
    R = np.array([[c, -s], [s, c]])
    A = R @ np.diag([1 / a**2, 1 / b**2]) @ R.T
    x0 = np.array([u0, v0])
    M = np.block([[A, (-A @ x0)[:, None]], [(-A @ x0)[None, :], np.array([[x0 @ A @ x0 - 1]])]])
    conic = Conic(-3.0 * M)  # any scale and sign
    np.testing.assert_allclose(conic.center, x0, atol=1e-10)
    assert conic.semi_axes == pytest.approx((a, b), rel=1e-12)
    assert conic.angle == pytest.approx(th, abs=1e-12)
    assert conic.area == pytest.approx(math.pi * a * b, rel=1e-12)
    t = np.linspace(0, 2 * np.pi, 40001)
    dense = x0 + (R @ np.stack([a * np.cos(t), b * np.sin(t)])).T
    bb = conic.bbox()
    assert bb == pytest.approx((dense[:, 0].min(), dense[:, 0].max(), dense[:, 1].min(),
                                dense[:, 1].max()), abs=1e-6)
    rng = np.random.default_rng(0)
    pts = x0 + rng.uniform(-60, 60, size=(40, 2))
    pts = np.vstack([pts, [[u0, v0], [u0 + a * c, v0 + a * s], [u0 - b * s, v0 + b * c]]])
    # near the axes (Eberly's special cases and their neighbourhoods)
    local = np.array([[5.0, 0.0], [5.0, 1e-9], [30.0, 1e-7], [0.0, 3.0], [1e-9, 50.0],
                      [60.0, 0.0], [-39.0, 2.0]])
    pts = np.vstack([pts, x0 + local @ R.T])
    brute = np.min(np.linalg.norm(pts[:, None, :] - dense[None, :, :], axis=2), axis=1)
    np.testing.assert_allclose(conic.distance(pts), brute, atol=2e-6)
    inside = ((pts - x0) @ R) ** 2 @ np.array([1 / a**2, 1 / b**2]) < 1
    assert np.array_equal(conic.contains(pts[:, 0], pts[:, 1]), inside)
    assert np.array_equal(conic.distance(pts, signed=True) < 0, inside)
    samp = conic.sample(100)
    area = 0.5 * np.sum(samp[:, 0] * np.roll(samp[:, 1], -1) - np.roll(samp[:, 0], -1) * samp[:, 1])
    assert area > 0
    assert np.max(conic.distance(samp)) < 1e-9
    assert not Conic(np.diag([1.0, -1.0, -1.0])).is_ellipse  # a hyperbola


def _bisected_distance(y0, y1, e0, e1):
    """Reference: the generic case of Eberly's bisection in log t, all 110 steps."""
    y0, y1 = np.abs(y0), np.abs(y1)
    r0 = (e0 / e1) ** 2
    z0, z1 = y0 / e0, y1 / e1
    g = z0 * z0 + z1 * z1 - 1.0
    n0 = r0 * z0
    lo, hi = np.log(z1), np.log(np.where(g < 0.0, 1.0, np.hypot(n0, z1)))
    for _ in range(110):
        mid = 0.5 * (lo + hi)
        t = np.exp(mid)
        pos = (n0 / (t + r0 - 1.0)) ** 2 + (z1 / t) ** 2 - 1.0 > 0.0
        lo, hi = np.where(pos, mid, lo), np.where(pos, hi, mid)
    t = np.exp(0.5 * (lo + hi))
    return np.hypot(r0 * y0 / (t + r0 - 1.0) - y0, y1 / t - y1)


def test_ellipse_distance_stops_early_with_the_numbers_of_every_step():
    """The bisection stops at its fixed point: the same numbers as all its steps, for
    one ellipse and for a batch of points of several ellipses (scene._distances)."""
    from epiopt.scene import _distances, _ellipse_distance

    rng = np.random.default_rng(4)
    y = rng.uniform(-80.0, 80.0, (300, 2))
    y = np.vstack([y, [[30.0, 1e-7], [1e-9, 50.0], [20.0, 13.0]]])
    for e0, e1 in ((40.0, 15.0), (25.0, 24.9), (60.0, 3.0)):
        got = _ellipse_distance(y[:, 0], y[:, 1], e0, e1)
        np.testing.assert_array_equal(got, _bisected_distance(y[:, 0], y[:, 1], e0, e1))
    c1 = Conic.from_ellipse(100.0, 90.0, 40.0, 15.0, 0.6)
    c2 = Conic.from_ellipse(200.0, 120.0, 12.0, 30.0, -0.3)
    p1, p2 = c1.sample(64), c2.sample(80)
    np.testing.assert_array_equal(_distances([(c2, p1), (c1, p2)]),
                                  np.r_[c2.distance(p1), c1.distance(p2)])


def test_conic_from_ellipse_against_the_parametric_curve():
    u0, v0, a, b, th = 150.0, 100.0, 40.0, 15.0, 0.6
    conic = Conic.from_ellipse(u0, v0, a, b, th)
    t = np.linspace(0, 2 * np.pi, 50, endpoint=False)
    c, s = math.cos(th), math.sin(th)
    u = u0 + c * a * np.cos(t) - s * b * np.sin(t)
    v = v0 + s * a * np.cos(t) + c * b * np.sin(t)
    np.testing.assert_allclose(conic(u, v), 0.0, atol=1e-12)
    assert conic(u0, v0) == pytest.approx(-1.0, abs=1e-12)  # normalised: -1 at the centre
    np.testing.assert_allclose(conic.center, [u0, v0], atol=1e-10)
    assert conic.semi_axes == pytest.approx((a, b), rel=1e-12)
    assert conic.angle == pytest.approx(th, abs=1e-12)
    # the first semi-axis need not be the major one
    tall = Conic.from_ellipse(0.0, 0.0, 10.0, 20.0, 0.3)
    assert tall.semi_axes == pytest.approx((20.0, 10.0), rel=1e-12)
    assert tall.angle == pytest.approx(0.3 - math.pi / 2, abs=1e-12)
    for bad in ((0.0, 1.0), (1.0, -2.0), (math.nan, 1.0)):
        with pytest.raises(SceneError, match="semi-axes must be positive"):
            Conic.from_ellipse(0.0, 0.0, *bad, 0.0)


@pytest.mark.parametrize("pose, what", [
    (PlanarPose(1.0, 0.0, 0.0), "behind the camera"),
    (PlanarPose(-0.7, 0.6, 0.0), "straddles the camera plane"),
])
def test_objects_behind_or_straddling_the_camera_raise(pose, what):
    scene = Scene(paper_camera(), (Sphere((-0.7, 0.4, -0.3), 0.1, name="ball"),))
    with pytest.raises(SceneError, match=what) as info:
        scene.apparent_contours(pose)
    assert "ball" in str(info.value)


def test_camera_inside_an_object_raises():
    scene = Scene(paper_camera(), (Sphere((0.0, 0.0, 0.0), 0.5),))
    with pytest.raises(SceneError, match="inside"):
        scene.apparent_contours(PlanarPose(0.1, 0.0, 0.0))


def test_paper_poses_are_the_papers():
    p = paper_poses()
    assert p["desired"].as_array() == pytest.approx([1.0, 0.0, math.pi])
    assert p["initial_circular"].as_array() == pytest.approx([0.5, -0.866, math.radians(120)],
                                                             abs=1e-3)
    assert p["initial_general"].as_array() == pytest.approx([1.0, -1.732, math.radians(120)],
                                                            abs=1e-3)
    # the general start is 1 m behind the circular one along its optical axis
    a, b = p["initial_general"], p["initial_circular"]
    axis = np.array([math.cos(b.alpha), math.sin(b.alpha)])
    np.testing.assert_allclose(b.position - a.position, axis, atol=1e-12)


def test_default_scene_stays_in_view_on_the_paper_trajectories():
    scene = default_scene()
    assert len(scene.objects) == 2
    assert {o.kind for o in scene.objects} == {"sphere", "ellipsoid"}
    # both 0.8 m from the centre of the circle, on a floor below the camera
    for o in scene.objects:
        assert math.hypot(*o.center[:2]) == pytest.approx(0.8, abs=1e-3)
        assert o.center[2] + o.semi_axes_array[2] < 0
    poses = circle_poses(31, -60.0, 0.0) + translation_poses(11)
    for pose in poses:
        vis = scene.visibility(pose, margin=8.0, min_gap=10.0)
        assert vis.ok, (pose, vis.problems)
        # objects below the horizon: no contour symmetric about v = v0
        assert all(v.bbox[2] > scene.camera.v0 for v in vis.objects)
    circ = load_scene("circular")
    for pose in circle_poses(13, -60.0, 0.0):
        assert circ.visibility(pose, margin=8.0).ok


def test_visibility_reports_overlap_and_leaving_the_image():
    scene = default_scene()
    vis = scene.visibility(PlanarPose(0.3, 0.0, math.pi))
    assert not vis.ok and any("outside" in p for p in vis.problems)
    # a camera on the line through both objects sees one behind the other
    a, b = (o.center[:2] for o in scene.objects)
    far = b + 2.5 * (b - a) / np.linalg.norm(b - a)
    heading = math.atan2(*(a - b)[::-1])
    vis = scene.visibility(PlanarPose(far[0], far[1], heading))
    assert any("overlap" in p for p in vis.problems)
    assert min(vis.gaps.values()) < 0
    with pytest.raises(SceneError, match="overlap"):
        scene.check_visible(PlanarPose(far[0], far[1], heading))


def test_issue_example_file_is_accepted(tmp_path):
    f = tmp_path / "scene.toml"
    f.write_text(ISSUE_EXAMPLE)
    scene = load_scene(f)
    cam = scene.camera
    assert (cam.fu, cam.fv, cam.u0, cam.v0, cam.width, cam.height) == (400, 400, 160, 120, 320,
                                                                      240)
    s, e = scene.objects
    assert isinstance(s, Sphere) and s.radius == 0.12
    np.testing.assert_array_equal(s.center, [0.0, 0.25, -0.35])
    assert isinstance(e, Ellipsoid) and e.yaw == pytest.approx(math.radians(30))
    np.testing.assert_array_equal(e.semi_axes, [0.09, 0.09, 0.16])


def test_shipped_scenes_load():
    assert {"default", "circular"} <= set(shipped_scenes())
    d1, d2 = default_scene(), load_scene("default")
    assert d1.camera == d2.camera and len(d1.objects) == len(d2.objects)
    assert d1.camera.principal_point == (160.0, 120.0)
    assert (d1.camera.width, d1.camera.height) == (320, 240)


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace("radius = 0.12", "raduis = 0.12"), "unknown key 'raduis'.*radius"),
    (lambda t: t.replace("radius = 0.12", ""), "missing key 'radius'"),
    (lambda t: t.replace("radius = 0.12", "radius = -0.12"), "radius must be positive"),
    (lambda t: t.replace("radius = 0.12", 'radius = "big"'), "radius must be a number"),
    (lambda t: t.replace("semi_axes = [0.09, 0.09, 0.16]", "semi_axes = [0.09, -0.09, 0.16]"),
     "semi_axes must be positive"),
    (lambda t: t.replace("semi_axes = [0.09, 0.09, 0.16]", "semi_axes = [0.09, 0.16]"),
     "3 components"),
    (lambda t: t.replace("fv = 400.0\n", ""), r"\[camera\]: missing key 'fv'"),
    (lambda t: t.replace("width = 320", "width = 320.5"), "width must be a positive integer"),
    (lambda t: t.replace("width = 320", "widht = 320"), "did you mean 'width'"),
    (lambda t: t.replace('kind = "sphere"', 'kind = "sphear"'), "unknown kind.*'sphere'"),
    (lambda t: t.replace('kind = "sphere"\n', ""), "missing key 'kind'"),
    (lambda t: t.replace("yaw_deg = 30.0", "yaw_deg = true"), "yaw_deg must be a number"),
    (lambda t: t.replace("[camera]", "[camera"), "invalid TOML"),
    (lambda t: t + "\n[extra]\nx = 1\n", "unknown key 'extra'"),
    (lambda t: t.replace("[[objects]]", "[[objs]]"), "unknown key 'objs'"),
])
def test_bad_scene_files_name_the_problem(tmp_path, edit, message):
    f = tmp_path / "bad.toml"
    f.write_text(edit(ISSUE_EXAMPLE))
    with pytest.raises(SceneError, match=message) as info:
        load_scene(f)
    assert "bad.toml" in str(info.value)


def test_missing_file_and_bad_values():
    with pytest.raises(SceneError, match="does not exist"):
        load_scene("/nonexistent/scene.toml")
    with pytest.raises(SceneError, match="no \\[\\[objects\\]\\]"):
        scene_from_dict({"camera": {"fu": 1, "fv": 1, "u0": 0, "v0": 0, "width": 2,
                                    "height": 2}, "objects": []})
    with pytest.raises(SceneError, match="radius must be positive"):
        Sphere((0, 0, 0), 0.0)
    with pytest.raises(SceneError, match="finite"):
        Ellipsoid((0, 0, float("nan")), (1, 1, 1))
    with pytest.raises(SceneError, match="Sphere or an Ellipsoid"):
        Scene(paper_camera(), ("ball",))


# ------------------------------------------------------------------ footprints
def test_a_spheres_footprint_is_a_circle_of_its_radius():
    s = Sphere(center=[1.0, -2.0, 0.3], radius=0.25)
    fp = s.footprint(64)
    assert fp.shape == (64, 2)
    np.testing.assert_allclose(np.hypot(fp[:, 0] - 1.0, fp[:, 1] + 2.0), 0.25, rtol=1e-12)
    np.testing.assert_array_equal(fp[0], fp[-1])  # closed polygon
    with pytest.raises(SceneError, match="n >= 3"):
        s.footprint(2)


def test_an_ellipsoids_footprint_is_its_shadow():
    a, b, yaw = 0.15, 0.11, math.radians(35.0)
    e = Ellipsoid(center=[0.4, 0.2, 0.11], semi_axes=[a, b, 0.07], yaw=yaw)
    fp = e.footprint(400)
    # in the object's own axes the points satisfy (x / a)^2 + (y / b)^2 = 1
    c, s = math.cos(yaw), math.sin(yaw)
    d = fp - [0.4, 0.2]
    x, y = d[:, 0] * c + d[:, 1] * s, -d[:, 0] * s + d[:, 1] * c
    np.testing.assert_allclose((x / a) ** 2 + (y / b) ** 2, 1.0, rtol=1e-12)
    # and they go all round it: the support in any direction is the ellipse's
    for phi in np.linspace(0.0, math.pi, 7):
        n = np.array([math.cos(phi), math.sin(phi)])
        m = np.array([n[0] * c + n[1] * s, -n[0] * s + n[1] * c])  # in object axes
        support = math.hypot(a * m[0], b * m[1])
        assert np.max(d @ n) == pytest.approx(support, rel=1e-4)


def test_an_object_hidden_inside_another_silhouette_is_not_visible():
    """A small sphere straight behind a large one: its contour lies wholly inside."""
    cam = default_scene().camera
    pose = PlanarPose(0.0, 0.0, 0.0)
    front = Sphere([1.0, 0.0, -0.2], 0.15)
    back = Sphere([2.0, 0.0, -0.4], 0.05)  # on the ray through the front sphere's centre
    scene = Scene(cam, (front, back))
    c_front, c_back = scene.apparent_contours(pose)
    inside = c_front.contains(*c_back.sample(64).T)
    assert np.all(inside)  # a precondition: the back contour is inside the front one
    vis = scene.visibility(pose)
    assert not vis.ok and min(vis.gaps.values()) < 0
    assert any("overlap" in p for p in vis.problems)
    # the gap's depth is that of the inner contour's deepest point (independent: the
    # distances of the inner samples to the outer ellipse)
    depth = np.max(-c_front.distance(c_back.sample(256), signed=True))
    assert min(vis.gaps.values()) == pytest.approx(-depth, rel=1e-9)
