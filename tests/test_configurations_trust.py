"""The trust benchmark's configuration sets (epiopt.configurations) against their definitions.

References computed here, not by the module: the mirror symmetry from the objects' point
quadrics and a reflection matrix built here; visibility and gaps from dense samples of the
exact contours; the meeting point of the optical axes from a 2x2 solve; the default
scene's other side of the circle from :meth:`Scene.visibility`; and the distribution of
the early-rejecting sampler against :func:`make_configurations` (two-sample
Kolmogorov-Smirnov tests), with the logical fact behind it (a scene that is usable is
usable object by object).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from factories import paper_camera
from scipy.stats import ks_2samp

from epiopt.configurations import (
    CIRCLE_RANGES,
    DEFAULT_CIRCLE_THETA_DEG,
    DEFAULT_RANGES,
    MIRROR_SHAPES,
    OBJECT_KINDS,
    ConfigurationRanges,
    accepts,
    circle_configurations,
    default_circle_pairs,
    draw_configurations,
    make_configurations,
    mirror_configurations,
    mirror_objects,
    random_object,
    recipe_objects,
)
from epiopt.errors import EpioptError
from epiopt.geometry import Camera, circular_pose
from epiopt.scene import Scene, default_scene

R = DEFAULT_RANGES


def _describe(configs):
    return [c.describe() for c in configs]


def _theta(c) -> float:
    return math.degrees((c.desired.alpha - c.actual.alpha + math.pi) % (2 * math.pi) - math.pi)


def _axes_meet(a, b) -> np.ndarray:
    da = np.array([math.cos(a.alpha), math.sin(a.alpha)])
    db = np.array([math.cos(b.alpha), math.sin(b.alpha)])
    t = np.linalg.solve(np.column_stack([da, -db]), np.array([b.x - a.x, b.y - a.y]))
    return np.array([a.x, a.y]) + t[0] * da


def _assert_usable(c, cam):
    """Every contour in both images with the margin, every two apart (dense samples)."""
    for pose in (c.actual, c.desired):
        pts = [k.sample(720) for k in c.scene.apparent_contours(pose)]
        for p in pts:
            assert np.all(p >= -0.5 + R.margin_px - 1e-6)
            assert np.all(p[:, 0] <= cam.width - 0.5 - R.margin_px + 1e-6)
            assert np.all(p[:, 1] <= cam.height - 0.5 - R.margin_px + 1e-6)
        for i in range(len(pts)):
            for j in range(i + 1, len(pts)):
                gap = np.min(np.linalg.norm(pts[i][:, None] - pts[j][None], axis=2))
                assert gap >= R.gap_px - 1e-6


# --------------------------------------------------------------------------- the sampler
def test_each_configuration_has_its_own_seeded_generator():
    cam = paper_camera()
    make = recipe_objects(placement="centre")
    whole, draws = draw_configurations(4, 5, cam, make)
    first, d1 = draw_configurations(2, 5, cam, make)
    rest, d2 = draw_configurations(2, 5, cam, make, start=2)
    assert _describe(whole) == _describe(first + rest) and draws == d1 + d2
    assert [c.index for c in whole] == [0, 1, 2, 3]
    assert _describe(draw_configurations(4, 6, cam, make)[0]) != _describe(whole)
    assert _describe(draw_configurations(1, (5,), cam, make, start=3)[0]) == _describe(whole[3:])


def test_a_usable_scene_is_usable_object_by_object():
    """What makes rejecting at the first unusable object equivalent to rejecting the draw."""
    cam, rng = paper_camera(), np.random.default_rng(2024)
    n_full = 0
    for _ in range(300):
        desired = circular_pose(rng.uniform(0, 2 * math.pi), rng.uniform(0.8, 1.3))
        actual = circular_pose(math.atan2(desired.y, desired.x) - math.radians(
            rng.uniform(-60, 60)), math.hypot(desired.x, desired.y) * rng.uniform(0.6, 1.6))
        floor = rng.uniform(0.3, 0.42)
        objs = tuple(random_object(rng, "rugby", *rng.uniform(-0.5, 0.5, 2), floor)
                     for _ in range(2))
        full = all(accepts(Scene(cam, objs), p) for p in (actual, desired))
        alone = all(accepts(Scene(cam, (o,)), p) for o in objs for p in (actual, desired))
        n_full += full
        assert alone or not full
    assert n_full >= 5  # the implication was exercised


def test_the_sampler_draws_the_distribution_of_make_configurations():
    cam = paper_camera()
    kw = {"kinds": ("sphere", "football")}
    ref, _ = make_configurations(80, 99, cam, **kw)
    got, _ = draw_configurations(80, 99, cam, recipe_objects(**kw))

    def dist(c):  # of the second object from the desired camera, metres
        return float(np.hypot(*(c.scene.objects[1].center[:2]
                                - np.array([c.desired.x, c.desired.y]))))

    for stat in (lambda c: abs(c.theta_deg), lambda c: c.p, lambda c: c.r_des, dist):
        assert ks_2samp([stat(c) for c in ref], [stat(c) for c in got]).pvalue > 1e-3
    # the test tells another distribution apart (|theta| from 20 deg instead of 5)
    other, _ = draw_configurations(80, 99, cam, recipe_objects(**kw),
                                   ranges=ConfigurationRanges(theta_abs_deg=(20.0, 60.0)))
    assert ks_2samp([abs(c.theta_deg) for c in ref],
                    [abs(c.theta_deg) for c in other]).pvalue < 1e-3
    for c in got:
        assert [o.name for o in c.scene.objects] == ["sphere", "football"]
        assert accepts(c.scene, c.actual) and accepts(c.scene, c.desired)


# --------------------------------------------------------------------------- the sets
@pytest.fixture(scope="module")
def circle():
    return circle_configurations(30, 41, paper_camera())[0]


def test_circle_set_is_symmetric_with_random_kinds_and_placements(circle):
    cam = paper_camera()
    half_fov = math.atan2(0.5 * cam.width, cam.fu)
    lo, hi = CIRCLE_RANGES.theta_abs_deg
    assert (lo, hi) == (2.0, 90.0)
    kinds, placements = set(), set()
    for c in circle:
        assert c.p == 1.0
        assert math.hypot(c.actual.x, c.actual.y) == pytest.approx(c.r_des)
        assert math.hypot(c.desired.x, c.desired.y) == pytest.approx(c.r_des)
        assert _theta(c) == pytest.approx(c.theta_deg)
        assert lo <= abs(c.theta_deg) <= hi
        assert len(c.scene.objects) == 2
        for o in c.scene.objects:
            assert o.name in OBJECT_KINDS
            kinds.add(o.name)
            v = o.center[:2] - np.array([c.desired.x, c.desired.y])
            bearing = (math.atan2(v[1], v[0]) - c.desired.alpha + math.pi) % (2 * math.pi)
            in_view = (R.object_distance_m[0] <= np.hypot(*v) <= R.object_distance_m[1]
                       and abs(bearing - math.pi) <= half_fov + 1e-12)
            near = np.hypot(*o.center[:2]) <= R.near_radius_m + 1e-12
            assert in_view or near
            placements.add("view" if in_view and not near else "centre" if near else "both")
    assert kinds == set(OBJECT_KINDS)
    assert {"view", "centre"} <= placements
    assert {np.sign(c.theta_deg) for c in circle} == {-1.0, 1.0}
    for c in circle[:6]:
        _assert_usable(c, cam)


def test_default_scene_pairs_lie_on_the_paper_circle():
    pairs, draws = default_circle_pairs(12, 43)
    scene = default_scene()
    lo, hi = DEFAULT_CIRCLE_THETA_DEG
    assert (lo, hi) == (2.0, 60.0) and draws >= 12
    for c in pairs:
        assert (c.desired.x, c.desired.y) == pytest.approx((1.0, 0.0))
        assert math.cos(c.desired.alpha - math.pi) == pytest.approx(1.0)
        assert math.hypot(c.actual.x, c.actual.y) == pytest.approx(1.0)
        phi = math.atan2(c.actual.y, c.actual.x)
        assert math.cos(c.actual.alpha - phi) == pytest.approx(-1.0)  # looks at the centre
        assert _theta(c) == pytest.approx(c.theta_deg)
        assert lo <= c.theta_deg <= hi  # the objects are in view from this side only
        assert [o.name for o in c.scene.objects] == [o.name for o in scene.objects]
        _assert_usable(c, scene.camera)
    # from the other side of the circle an object leaves the image
    for th in (5.0, 30.0, 55.0):
        assert not scene.visibility(circular_pose(math.radians(th)), margin=R.margin_px).ok


def _reflection(c1, c2) -> np.ndarray:
    """Homogeneous reflection about the vertical plane through two points."""
    d = (c2 - c1)[:2] / np.linalg.norm((c2 - c1)[:2])
    n = np.array([-d[1], d[0], 0.0])
    M = np.eye(4)
    M[:3, :3] -= 2.0 * np.outer(n, n)
    M[:3, 3] = 2.0 * (n @ c1) * n
    return M


def test_mirror_scenes_have_a_mirror_plane():
    configs, _ = mirror_configurations(24, 47, paper_camera())
    shapes = set()
    for c in configs:
        a, b = c.scene.objects
        M = _reflection(a.center, b.center)
        assert np.allclose(M @ M, np.eye(4))
        for o in (a, b):
            shapes.add(o.name)
            Q = o.quadric()
            assert np.allclose(M.T @ Q @ M, Q, atol=1e-9 * np.abs(Q).max())
        meet = _axes_meet(c.actual, c.desired)
        for o in (a, b):
            assert np.hypot(*(o.center[:2] - meet)) <= R.near_radius_m + 1e-9
    assert shapes == set(MIRROR_SHAPES)
    for c in configs[:4]:
        _assert_usable(c, paper_camera())


def test_a_turned_spheroid_breaks_the_mirror_plane():
    """The reference test above can fail: the default scene has no mirror plane."""
    a, b = default_scene().objects
    M = _reflection(a.center, b.center)
    Q = a.quadric()
    assert not np.allclose(M.T @ Q @ M, Q, atol=1e-6 * np.abs(Q).max())


def test_three_objects_and_a_small_focal_length():
    cam = paper_camera()
    three, _ = draw_configurations(3, 53, cam, recipe_objects(("rugby",) * 3, "centre"))
    for c in three:
        assert len(c.scene.objects) == 3
        meet = _axes_meet(c.actual, c.desired)
        for o in c.scene.objects:
            assert np.hypot(*(o.center[:2] - meet)) <= R.near_radius_m + 1e-9
        _assert_usable(c, cam)
    small = Camera(250.0, 250.0, 160.0, 120.0, 320, 240)
    for c in draw_configurations(3, 59, small, recipe_objects(placement="centre"))[0]:
        assert c.scene.camera is small
        _assert_usable(c, small)


def test_bad_arguments_are_errors():
    cam = paper_camera()
    with pytest.raises(EpioptError, match="unknown mirror shape"):
        mirror_objects(shapes=("cube",))
    with pytest.raises(EpioptError, match="unknown object kind"):
        recipe_objects(("cube",))
    with pytest.raises(EpioptError, match="placement"):
        recipe_objects(placement="floor")
    impossible = ConfigurationRanges(min_semi_axis_px=1e4)
    with pytest.raises(EpioptError, match="not accepted in 20 draws"):
        draw_configurations(1, 0, cam, recipe_objects(), ranges=impossible,
                            max_draws_per_config=20)
    with pytest.raises(EpioptError, match="in view"):
        default_circle_pairs(1, 0, theta_abs_deg=(170.0, 175.0), max_draws_per_config=20)
