"""Drawings (epiopt.plotting) and the outline of an object seen from above.

Independent references: lines written down from two points they pass through, the
dual conic (a line is tangent to an ellipse iff ``l^T C^-1 l = 0``), a sphere's shadow
(a circle of its radius) and an ellipsoid's shadow written from its semi-axes and yaw
(not from its shape matrix).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from epiopt import PlanarPose, SceneError
from epiopt.geometry import inverse_displacements
from epiopt.plotting.lines import (
    clip_line,
    draw_footprint,
    epipolar_line,
    image_box,
    tangent_segment,
)
from epiopt.plotting.servo import animate_result, plot_trajectory
from epiopt.scenario import load_scenario
from epiopt.scene import Ellipsoid, Sphere, default_scene
from epiopt.simulation import simulate
from epiopt.tangents import conic_tangents

PP = (160.0, 120.0)


# ---------------------------------------------------------------- lines

@pytest.mark.parametrize("rho", [0.0, 2e-3, -5e-4, 0.05])
def test_epipolar_line_passes_through_the_epipole_and_the_point(rho):
    point = np.array([203.5, 97.25])
    line = epipolar_line(rho, point, PP)
    assert math.hypot(line[0], line[1]) == pytest.approx(1.0)
    assert line @ [*point, 1.0] == pytest.approx(0.0, abs=1e-9)
    if rho == 0.0:  # the epipole at infinity on the horizon: a horizontal line
        assert line[0] == 0.0 and -line[2] / line[1] == pytest.approx(point[1])
    else:  # e = (u0 + 1/rho, v0)
        assert line @ [PP[0] + 1.0 / rho, PP[1], 1.0] == pytest.approx(0.0, abs=1e-7)
    # the same line from a second point of it, centred coordinates, not normalised
    e2 = epipolar_line(rho, point - PP, PP, centred=True, normalise=False)
    np.testing.assert_allclose(e2 / math.hypot(e2[0], e2[1]), line, atol=1e-12)


def test_epipolar_line_of_a_label_is_the_closed_form():
    # the line through e with label eta (intercept with u = u0): centred (-rho eta, -1, eta)
    rho, eta = 3e-3, -17.5
    line = epipolar_line(rho, (0.0, eta), PP, centred=True, normalise=False)
    a, b, c = -rho * eta, -1.0, eta
    np.testing.assert_array_equal(line, [a, b, c - a * PP[0] - b * PP[1]])


def test_clip_line_against_hand_computed_segments():
    box = (0.0, 10.0, 0.0, 5.0)
    # v = 0.5 u + 1: enters at (0, 1), leaves through the bottom edge v = 5 at u = 8
    seg = clip_line([0.5, -1.0, 1.0], box)
    np.testing.assert_allclose(sorted(map(tuple, seg)), [(0.0, 1.0), (8.0, 5.0)])
    seg = clip_line([1.0, 0.0, -3.0], box)  # the vertical u = 3
    np.testing.assert_allclose(sorted(map(tuple, seg)), [(3.0, 0.0), (3.0, 5.0)])
    assert clip_line([0.0, 1.0, -7.0], box) is None  # v = 7 misses the box
    assert clip_line([0.0, 0.0, 1.0], box) is None and clip_line([np.nan, 1, 0], box) is None
    assert image_box(320, 240) == (-0.5, 319.5, -0.5, 239.5)


def test_tangent_segments_are_tangent_to_the_exact_conics():
    scene = default_scene()
    cam = scene.camera
    actual, desired = PlanarPose.from_degrees(0.5, -0.866, 120.0), PlanarPose(1.0, 0.0, math.pi)
    rho_a, _ = inverse_displacements(cam, actual, desired)
    box = image_box(cam.width, cam.height)
    for conic in scene.apparent_contours(actual):
        t = conic_tangents(conic.matrix, rho_a, cam.principal_point)
        for x in t.points:
            seg = tangent_segment(rho_a, x, cam.principal_point, box)
            assert seg is not None
            assert np.all((seg[:, 0] >= box[0] - 1e-9) & (seg[:, 0] <= box[1] + 1e-9))
            assert np.all((seg[:, 1] >= box[2] - 1e-9) & (seg[:, 1] <= box[3] + 1e-9))
            # the line through the two end points, tangent to the conic: l^T C^-1 l = 0
            line = np.cross([*seg[0], 1.0], [*seg[1], 1.0])
            line /= np.linalg.norm(line[:2])
            dual = np.linalg.inv(conic.matrix)
            scale = abs(np.linalg.eigvalsh(dual)).max()
            assert abs(line @ dual @ line) < 1e-9 * scale * np.dot(line, line)
            assert abs(line @ [*x, 1.0]) < 1e-6  # through the tangency point
            # and through the epipole (u0 + 1/rho, v0)
            assert abs(line @ [cam.u0 + 1.0 / rho_a, cam.v0, 1.0]) < 1e-6


# ---------------------------------------------------------------- footprints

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


# ---------------------------------------------------------------- runs

def test_plot_trajectory_draws_the_path_and_the_objects():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenario = load_scenario("exp_general_motion")
    res = simulate(scenario, measurement="ideal", duration_s=3.0)
    ax = plot_trajectory(res, scene=scenario.scene)
    try:
        fills = [p for p in ax.patches if hasattr(p, "get_xy")]
        assert len(fills) == len(scenario.scene.objects)
        for patch, obj in zip(fills, scenario.scene.objects, strict=True):
            np.testing.assert_allclose(patch.get_xy()[:-1], obj.footprint()[:-1], atol=1e-12)
        path = np.vstack([ln.get_xydata() for ln in ax.lines if len(ln.get_xydata()) > 1])
        assert np.isin(res.poses[-1, :2], path).all()  # the path runs to the end pose
        draw_footprint(ax, scenario.scene.objects[0].footprint(), "again")
        assert len([p for p in ax.patches if hasattr(p, "get_xy")]) == len(fills) + 1
    finally:
        plt.close(ax.figure)


@pytest.mark.slow
def test_animation_writes_a_gif(tmp_path):
    scenario = load_scenario("exp_general_motion").replace(duration_s=2.0)
    res = simulate(scenario)
    path = animate_result(res, tmp_path / "a.gif", scenario=scenario, max_frames=4)
    from PIL import Image

    with Image.open(path) as im:
        assert im.format == "GIF" and im.n_frames == 4
