"""Eq. (10), the tangent-ratio constraint, and the label scale of the notes, on exact conics.

For the exact epipoles of a pose pair, the outer epipolar tangents from e_a to the
apparent contour in the actual view and from e_d in the desired view touch the images of
the same frontier points. Eq. (10) says tan(g'_1)/tan(g'_2) = tan(g_1)/tan(g_2) for the
angles of those tangents with the horizon. The reference here is the exact image conic
of each object (dual quadric) and the exact conic tangents, not a fitted contour.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from factories import random_pose_pairs

from epiopt import geometry as g
from epiopt.scene import default_scene
from epiopt.tangents import conic_tangents


def tan_angles_with_horizon(tangents, rho, principal_point):
    """tan of the angle between each tangent line and the horizon v = v0 (signed)."""
    out = []
    u0, v0 = principal_point
    for (u, v) in tangents.points:
        if rho == 0.0:
            out.append(0.0)  # lines parallel to the horizon (epipole at infinity)
        else:
            eu = u0 + 1.0 / rho  # epipole pixel position on the horizon
            out.append((v - v0) / (u - eu))
    return np.array(out)


@pytest.mark.parametrize("pair", random_pose_pairs(20, seed=5))
def test_eq10_tan_ratio_and_label_scale_hold_for_exact_epipoles(pair):
    actual, desired = pair
    scene = default_scene()
    cam = scene.camera
    rho_a, rho_d = g.inverse_displacements(cam, actual, desired)
    labels_a, labels_d = [], []
    for c_a, c_d in zip(scene.apparent_contours(actual), scene.apparent_contours(desired)):
        t_a = conic_tangents(c_a.matrix, rho_a, cam.principal_point)
        t_d = conic_tangents(c_d.matrix, rho_d, cam.principal_point)
        tan_a = tan_angles_with_horizon(t_a, rho_a, cam.principal_point)
        tan_d = tan_angles_with_horizon(t_d, rho_d, cam.principal_point)
        # Eq. (10): the ratio of the two tangents' slopes is the same in both views
        assert tan_a[0] / tan_a[1] == pytest.approx(tan_d[0] / tan_d[1], rel=1e-7)
        labels_a.extend(t_a.labels)
        labels_d.extend(t_d.labels)
    # label form (notes section 3): eta_d = kappa eta_a with one kappa for all tangents,
    # and with fu known |kappa| = sqrt((1 + fu^2 rho_a^2) / (1 + fu^2 rho_d^2)) (notes 5)
    kappa = np.array(labels_d) / np.array(labels_a)
    np.testing.assert_allclose(kappa, kappa[0], rtol=1e-7)
    expected = math.sqrt((1 + (cam.fu * rho_a) ** 2) / (1 + (cam.fu * rho_d) ** 2))
    assert abs(kappa[0]) == pytest.approx(expected, rel=1e-7)


def test_wrong_epipoles_break_eq10():
    actual, desired = random_pose_pairs(1, seed=9)[0]
    scene = default_scene()
    cam = scene.camera
    rho_a, rho_d = g.inverse_displacements(cam, actual, desired)
    rho_a = rho_a * 1.5 + 1e-3  # a wrong guess
    kappas = []
    for c_a, c_d in zip(scene.apparent_contours(actual), scene.apparent_contours(desired)):
        t_a = conic_tangents(c_a.matrix, rho_a, cam.principal_point)
        t_d = conic_tangents(c_d.matrix, rho_d, cam.principal_point)
        kappas.extend(np.array(t_d.labels) / np.array(t_a.labels))
    assert np.ptp(kappas) > 1e-3 * np.abs(kappas).max()
