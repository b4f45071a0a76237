"""Rendered images, against exact conics and independent references.

References: a fine point grid for the coverage of a square by a half-plane; the closed-form
area of an ellipse for the rendered coverage; ray/sphere intersection written here for
occlusion.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from factories import (
    circular_initial_pose,
    desired_pose,
    one_sphere_scene,
    paper_camera,
    paper_scene,
)

from epiopt import PlanarPose, SceneError
from epiopt.rendering import coverage_maps, render, square_coverage
from epiopt.scene import Scene, Sphere


def test_square_coverage_matches_a_fine_grid():
    g = (np.arange(600) + 0.5) / 600 - 0.5
    gu, gv = np.meshgrid(g, g)
    rng = np.random.default_rng(3)
    for _ in range(40):
        th = rng.uniform(0, 2 * np.pi)
        d = rng.uniform(-0.8, 0.8)
        nu, nv = math.cos(th), math.sin(th)
        ref = np.mean(d + gu * nu + gv * nv < 0.0)  # inside: negative signed distance
        assert square_coverage(d, nu, nv) == pytest.approx(ref, abs=3e-3)
    assert square_coverage(0.0, 1.0, 0.0) == 0.5
    assert square_coverage(-0.2, 0.0, 1.0) == pytest.approx(0.7)


@pytest.mark.parametrize("supersample, tol", [(1, 1.0), (4, 0.1)])
def test_rendered_coverage_has_the_exact_area(supersample, tol):
    # the tangent-line coverage of a (sub-)pixel of side h overestimates a convex object
    # by about kappa h^3 / 12 per edge (sub-)pixel: 0.5 px^2 in all at h = 1
    scene = paper_scene()
    pose = circular_initial_pose()
    cover = coverage_maps(scene, pose, supersample=supersample)
    for k, conic in enumerate(scene.apparent_contours(pose)):
        a, b = conic.semi_axes
        assert cover[k].sum() == pytest.approx(math.pi * a * b, abs=tol)
    img = render(scene, pose, supersample=supersample)
    albedo, bg = scene.objects[0].albedo, scene.background
    total = sum(math.pi * np.prod(c.semi_axes) for c in scene.apparent_contours(pose))
    assert ((img - bg) / (albedo - bg)).sum() == pytest.approx(total, abs=2 * tol)
    assert img.dtype == np.float64 and img.shape == (240, 320)


def first_hit(scene, pose, u, v):
    """Index of the sphere first hit by the ray of pixel (u, v), -1 for none (reference)."""
    cam = scene.camera
    a = pose.alpha
    d = (math.sin(a) * (u - cam.u0) / cam.fu * np.array([1, 0, 0.0])
         + np.array([math.cos(a), math.sin(a), 0.0]))
    d = np.array([math.cos(a) + math.sin(a) * (u - cam.u0) / cam.fu,
                  math.sin(a) - math.cos(a) * (u - cam.u0) / cam.fu,
                  -(v - cam.v0) / cam.fv])
    C = np.array([pose.x, pose.y, 0.0])
    best, arg = np.inf, -1
    for k, s in enumerate(scene.objects):
        oc = C - s.center
        b = d @ oc
        disc = b * b - (d @ d) * (oc @ oc - s.radius**2)
        if disc >= 0:
            t = (-b - math.sqrt(disc)) / (d @ d)
            if 0 < t < best:
                best, arg = t, k
    return arg


def test_occlusion_front_object_wins():
    cam = paper_camera()
    near = Sphere((-0.2, 0.05, -0.25), 0.1, albedo=0.9, name="near")
    far = Sphere((-1.0, -0.05, -0.3), 0.2, albedo=0.5, name="far")
    for objects in ((near, far), (far, near)):  # the scene order must not matter
        scene = Scene(cam, objects, background=0.1)
        pose = desired_pose()
        vis = scene.visibility(pose)
        assert min(vis.gaps.values()) < 0  # they do overlap in the image
        cover = coverage_maps(scene, pose)
        img = render(scene, pose, supersample=4)
        k_near = objects.index(near)
        conic_near = scene.apparent_contours(pose)[k_near]
        assert cover[k_near].sum() == pytest.approx(conic_near.area, abs=0.1)
        assert cover[1 - k_near].sum() < scene.apparent_contours(pose)[1 - k_near].area - 100
        assert np.all(cover.sum(0) <= 1 + 1e-12)
        rows, cols = np.nonzero((cover.max(0) > 0.999) | (cover.sum(0) < 1e-9))
        rng = np.random.default_rng(0)
        for i in rng.choice(len(rows), 300, replace=False):
            r, c = rows[i], cols[i]
            hit = first_hit(scene, pose, c, r)
            expect = {-1: 0.1, 0: objects[0].albedo, 1: objects[1].albedo}[hit]
            assert img[r, c] == pytest.approx(expect, abs=1e-9)


def test_render_noise_blur_shading_and_types():
    scene = paper_scene()
    pose = desired_pose()
    clean = render(scene, pose)
    a = render(scene, pose, noise_sigma=0.02, seed=5)
    b = render(scene, pose, noise_sigma=0.02, seed=5)
    c = render(scene, pose, noise_sigma=0.02, seed=6)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert np.std(a - clean) == pytest.approx(0.02, rel=0.05)
    blurred = render(scene, pose, blur_sigma=1.5)
    assert blurred.sum() == pytest.approx(clean.sum(), rel=1e-6)  # blur keeps the mass
    assert np.abs(np.diff(blurred, axis=1)).max() < np.abs(np.diff(clean, axis=1)).max()
    shaded = render(scene, pose, shading=0.6)
    inside = coverage_maps(scene, pose).sum(0) > 1 - 1e-12
    assert shaded[inside].std() > 0.01 and clean[inside].std() < 1e-12
    assert np.all(shaded[inside] <= scene.objects[0].albedo + 1e-12)
    u8 = render(scene, pose, dtype=np.uint8)
    assert u8.dtype == np.uint8 and np.abs(u8 / 255.0 - clean).max() <= 0.5 / 255 + 1e-12


@pytest.mark.parametrize("kwargs, message", [
    ({"supersample": 0}, "supersample"), ({"supersample": 2.5}, "supersample"),
    ({"shading": 1.5}, "shading"), ({"blur_sigma": -1.0}, "blur_sigma"),
    ({"noise_sigma": float("nan")}, "noise_sigma"), ({"light": (0, 0, 0)}, "light"),
    ({"dtype": np.int16}, "dtype"), ({"background": 2.0}, "background"),
])
def test_render_rejects_bad_arguments(kwargs, message):
    with pytest.raises(SceneError, match=message):
        render(paper_scene(), desired_pose(), **kwargs)


def test_render_objects_behind_or_straddling():
    scene = one_sphere_scene()
    img = render(scene, PlanarPose(1.0, 0.0, 0.0))  # facing away: nothing to draw
    assert np.all(img == scene.background)
    with pytest.raises(SceneError, match="straddles"):
        render(scene, PlanarPose(-0.7, 0.5, 0.0))
