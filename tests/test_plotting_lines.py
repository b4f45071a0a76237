"""The shared geometry of drawing (epiopt.plotting.lines).

Independent references: lines written down from two points they pass through, the
closed form of the line of a label, hand-computed clipped segments, and the dual conic
(a line is tangent to an ellipse iff ``l^T C^-1 l = 0``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from epiopt import PlanarPose
from epiopt.geometry import inverse_displacements
from epiopt.plotting.lines import clip_line, epipolar_line, image_box, tangent_segment
from epiopt.scene import default_scene
from epiopt.tangents import conic_tangents

PP = (160.0, 120.0)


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
