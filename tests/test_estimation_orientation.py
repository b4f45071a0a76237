"""epiopt.estimation.orientation: oriented epipoles, relative rotation, cheirality.

References: camera poses drawn independently, points projected with
:func:`epiopt.geometry.projection_matrix`, the baseline's camera-frame components of
:func:`epiopt.geometry.baseline_in_camera` (whose sign says in front or behind).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from factories import desired_pose, paper_camera
from hypothesis import given, settings
from hypothesis import strategies as st

from epiopt.contours import fit_closed_bspline
from epiopt.estimation import EpipoleEstimator
from epiopt.estimation.orientation import orient, orient_any
from epiopt.geometry import (
    PlanarPose,
    baseline_in_camera,
    circular_pose,
    inverse_displacements,
    projection_matrix,
    wrap_angle,
)
from epiopt.scene import Ellipsoid, Scene

CAM = paper_camera()


def centred_projection(pose, X):
    x = projection_matrix(CAM, pose) @ np.append(X, 1.0)
    return np.array([x[0] / x[2] - CAM.u0, x[1] / x[2] - CAM.v0]), x[2]


@settings(max_examples=60, deadline=None)
@given(st.floats(-2.5, 2.5), st.floats(-2.5, 2.5), st.floats(-math.pi, math.pi),
       st.floats(-1.0, 1.0))
def test_orientation_and_rotation_of_random_pose_pairs(xa, ya, heading_noise, spread):
    """Points in front of both cameras: the signs and the rotation are recovered."""
    d = PlanarPose(0.0, 0.0, 0.0)
    # camera a looks at the point cloud near (2, 0) from a random place
    target = np.array([2.0, 0.3 * spread])
    if math.hypot(xa - target[0], ya - target[1]) < 0.5 or math.hypot(xa, ya) < 0.2:
        return
    alpha = math.atan2(target[1] - ya, target[0] - xa) + 0.3 * heading_noise
    a = PlanarPose(xa, ya, alpha)
    rng = np.random.default_rng(abs(hash((xa, ya))) % 2**32)
    pts_a, pts_d = [], []
    for _ in range(6):
        X = np.array([target[0] + rng.uniform(-0.2, 0.2), target[1] + rng.uniform(-0.2, 0.2),
                      rng.uniform(-0.4, -0.1)])
        pa, za = centred_projection(a, X)
        pd, zd = centred_projection(d, X)
        if za <= 0.05 or zd <= 0.05:
            return  # not in front of both (a precondition of the test)
        pts_a.append(pa)
        pts_d.append(pd)
    rho_a, rho_d = inverse_displacements(CAM, a, d)
    if not (math.isfinite(rho_a) and math.isfinite(rho_d)):
        return
    o, why = orient(rho_a, rho_d, np.array(pts_a), np.array(pts_d), CAM.fu)
    assert o is not None, why
    (_, z_a), (_, z_d) = baseline_in_camera(a, d)
    if o.n_checked:
        for sign, z in ((o.sign_a, z_a), (o.sign_d, z_d)):
            if abs(z) > 1e-9:  # (a baseline in the image plane has no side)
                assert sign == (1 if z > 0 else -1)
        assert abs(math.degrees(wrap_angle(math.radians(o.theta_deg) - (d.alpha - a.alpha)))) \
            < 1e-6
        assert np.all(o.depths[:, 0] > 0) and np.all(o.depths[:, 1] > 0)


def test_points_behind_the_cameras_reject_every_orientation():
    a, d = circular_pose(math.radians(-40), 1.2), desired_pose()
    rho_a, rho_d = inverse_displacements(CAM, a, d)
    # two points in front of both cameras, and the images of a point behind both: its rays
    # meet behind the cameras under the true orientation, and the other orientations put
    # the first two behind
    X = [np.array([-0.6, 0.4, -0.3]), np.array([-0.8, 0.2, -0.3])]
    pa = np.array([centred_projection(a, x)[0] for x in X])
    pd = np.array([centred_projection(d, x)[0] for x in X])
    o, _ = orient(rho_a, rho_d, pa, pd, CAM.fu)
    assert o is not None and o.n_checked == 2
    behind = np.array([2.0, -0.5, -0.3])
    (qa, za), (qd, zd) = centred_projection(a, behind), centred_projection(d, behind)
    assert za < 0 and zd < 0  # a precondition: behind both cameras
    o, why = orient(rho_a, rho_d, np.vstack([pa, qa]), np.vstack([pd, qd]), CAM.fu)
    assert o is None and "cheirality" in why


@pytest.mark.parametrize("phi,r", [(-40, 1.2), (-10, 0.8), (25, 1.5)])
def test_estimates_report_the_true_rotation(phi, r):
    scene = Scene(CAM, (
        Ellipsoid([-0.65, 0.55, -0.35], [0.15, 0.07, 0.08], yaw=math.radians(-40)),
        Ellipsoid([-0.8, 0.2, -0.25], [0.06, 0.12, 0.07], yaw=math.radians(25)),
    ))
    a, d = circular_pose(math.radians(phi), r), desired_pose()
    sa = [fit_closed_bspline(c.sample(400), n_ctrl=48) for c in scene.apparent_contours(a)]
    sd = [fit_closed_bspline(c.sample(400), n_ctrl=48) for c in scene.apparent_contours(d)]
    res = EpipoleEstimator(2, calibrated=True).solve(sa, sd, CAM.principal_point,
                                                     focal=CAM.fu)
    assert res.success, res.reason
    theta = math.degrees(wrap_angle(d.alpha - a.alpha))
    assert res.theta_deg == pytest.approx(theta, abs=0.05)
    (_, z_a), (_, z_d) = baseline_in_camera(a, d)
    best = [m for m in res.minima if m.rho_a == res.rho_a][0]
    assert best.orientation.sign_a == (1 if z_a > 0 else -1)
    assert best.orientation.sign_d == (1 if z_d > 0 else -1)


def test_orient_any_is_orient_with_the_first_focal_length_that_fits():
    """Reference: orient with one focal length at a time, in the order given."""
    rng = np.random.default_rng(5)
    pa = rng.uniform(-150.0, 150.0, (6, 2))
    pd = pa + rng.uniform(-30.0, 30.0, (6, 2))
    # the first focal length fits, a later one, only the third, none
    for rho_a, rho_d in ((-4e-3, 3e-3), (2e-3, -1e-3), (5e-3, 5e-3), (-1e-3, -2e-2)):
        focals = [40.0, 400.0, 4000.0, 150.0]
        ref = (None, "")
        for f in focals:
            ref = orient(rho_a, rho_d, pa, pd, f)
            if ref[0] is not None:
                break
        got = orient_any(rho_a, rho_d, pa, pd, focals)
        assert (got[0] is None) == (ref[0] is None)
        assert got[1] == ref[1]
        if ref[0] is not None:
            assert got[0].to_dict() == ref[0].to_dict()
            np.testing.assert_array_equal(got[0].depths, ref[0].depths)
