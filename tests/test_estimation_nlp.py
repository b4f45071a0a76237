"""The default NLP form (epiopt.estimation.nlp): recovery of exact epipoles, every variant.

References (none computed by the code under test): exact apparent contours (conics of
spheres and ellipsoids, sampled densely and fitted by closed B-splines with many control
points); exact epipoles of :func:`epiopt.geometry.inverse_displacements` and the ratio
``p = r_act / r_des`` of :func:`epiopt.geometry.relative_configuration`; exact epipolar
tangents of a conic (:func:`epiopt.tangents.conic_tangents`, closed form) for the label
scale the calibrated variant's constraint encodes; the tangency points of
:func:`epiopt.tangents.tangent_parameters` (bracketed roots, a second method) for the
NLP's constraints and objective evaluated at the truth.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from factories import (
    circular_scene,
    desired_pose,
    estimate_error,
    estimation_scene,
    exact_splines,
    min_estimate_error,
    paper_camera,
)

from epiopt.estimation import EpipoleEstimator, EstimatorOptions
from epiopt.estimation.nlp import build_default
from epiopt.geometry import PlanarPose, circular_pose, inverse_displacements, relative_configuration
from epiopt.tangents import conic_tangents

CAM = paper_camera()
PP = CAM.principal_point
SCENE = estimation_scene()


@pytest.mark.parametrize("phi,r", [(-60, 1.5), (-20, 1.2), (-10, 0.8), (15, 1.6)])
def test_label_scale_is_p_and_follows_the_focal_length(phi, r):
    """eta_d = kappa eta_a with kappa = p, and kappa^2 = (1 + fu^2 rho_a^2)/(1 + fu^2 rho_d^2).

    Exact conic tangents at the true epipoles (design notes, sections 3 and 5); this is
    the calibrated variant's constraint, and the sign of m_s is that of sin(theta).
    """
    a, d = circular_pose(math.radians(phi), r), desired_pose()
    ra, rd = inverse_displacements(CAM, a, d)
    rc = relative_configuration(a, d)
    for ca_, cd_ in zip(SCENE.apparent_contours(a), SCENE.apparent_contours(d), strict=True):
        la = conic_tangents(ca_.matrix, ra, PP).labels
        ld = conic_tangents(cd_.matrix, rd, PP).labels
        np.testing.assert_allclose(ld / la, rc["p"], rtol=1e-9)
    focal = math.sqrt((1 + CAM.fu**2 * ra**2) / (1 + CAM.fu**2 * rd**2))
    assert focal == pytest.approx(rc["p"], rel=1e-12)
    assert math.copysign(1.0, ra - rd) == math.copysign(1.0, math.sin(rc["theta"]))


@pytest.mark.parametrize("phi,r", [
    (-60, 1.5), (-30, 1.2), (-10, 0.8), (15, 1.6),  # both signs of theta
    (-1, 1.0), (-0.5, 1.0), (-2, 1.01),               # near the goal: rho ~ 0
])
def test_general_recovers_exact_epipoles(general_estimator, phi, r):
    a, d = circular_pose(math.radians(phi), r), desired_pose()
    truth = inverse_displacements(CAM, a, d)
    res = general_estimator.solve(exact_splines(SCENE, a), exact_splines(SCENE, d), PP,
                                  focal=CAM.fu)
    assert res.success, res.reason
    assert estimate_error(res, truth) < 0.01
    if abs(phi) >= 10:  # near the goal the focal length is not determined (rho ~ 0)
        assert res.focal_implied == pytest.approx(CAM.fu, rel=0.02)
        assert res.to_dict()["focal_implied"] == pytest.approx(res.focal_implied)
    assert res.kappa == pytest.approx(relative_configuration(a, d)["p"], rel=1e-3)
    assert res.m_a == pytest.approx(truth[0] + truth[1], rel=1e-3, abs=1e-6)
    assert res.m_s == pytest.approx(truth[0] - truth[1], rel=1e-3, abs=1e-6)
    assert res.objective < 1e-10
    assert res.variant == "general" and res.method == "nlp" and not res.warm


def test_general_recovers_aligned_cameras_and_negative_p():
    """Epipoles near the principal point (forward motion) and p < 0 (o behind a camera).

    The homogeneous-angle chart covers the principal point; kappa_sign = 0 allows p < 0,
    which the default (+1, the paper's configurations) refuses.
    """
    a, d = PlanarPose(1.8, 0.05, math.pi + math.radians(4.0)), desired_pose()
    p = relative_configuration(a, d)["p"]
    assert p < 0
    truth = inverse_displacements(CAM, a, d)
    sa, sd = exact_splines(SCENE, a), exact_splines(SCENE, d)
    res = EpipoleEstimator(2, options=EstimatorOptions(kappa_sign=0)).solve(sa, sd, PP)
    assert res.success, res.reason
    assert estimate_error(res, truth) < 0.01
    assert res.kappa == pytest.approx(p, rel=1e-3)
    default = EpipoleEstimator(2).solve(sa, sd, PP)
    assert all(m.kappa > 0 for m in default.minima)
    assert not default.success or estimate_error(default, truth) > 0.01


@pytest.mark.parametrize("phi,r", [(-45, 1.4), (-15, 0.9)])
def test_calibrated_recovers_exact_epipoles(phi, r):
    a, d = circular_pose(math.radians(phi), r), desired_pose()
    truth = inverse_displacements(CAM, a, d)
    sa, sd = exact_splines(SCENE, a), exact_splines(SCENE, d)
    res = EpipoleEstimator(2, calibrated=True).solve(sa, sd, PP, focal=CAM.fu)
    assert res.success and res.variant == "calibrated"
    assert estimate_error(res, truth) < 0.01
    # one ellipsoid with the focal length: square, several exact roots; the truth is listed
    one = EpipoleEstimator(1, calibrated=True).solve(sa[:1], sd[:1], PP, focal=CAM.fu)
    # (an ambiguous estimate is not a usable one: success is False, every candidate kept)
    assert one.ambiguous and not one.success and len(one.candidates) >= 2
    assert min_estimate_error(one, truth) < 0.01


def test_a_fit_without_a_spare_condition_is_not_vouched_for():
    """One ellipsoid with the focal length: two tangent equations for two unknowns. From
    the true epipoles alone the solve finds the truth, a single exact minimum, and still
    fails: a wrong root would fit the contours as exactly."""
    a, d = circular_pose(math.radians(-30), 1.2), desired_pose()
    truth = inverse_displacements(CAM, a, d)
    sa, sd = exact_splines(SCENE, a)[:1], exact_splines(SCENE, d)[:1]
    res = EpipoleEstimator(1, calibrated=True).solve(sa, sd, PP, focal=CAM.fu,
                                                     starts=[truth])
    assert len(res.candidates) == 1 and not res.ambiguous and res.dof == 0
    assert estimate_error(res, truth) < 0.01
    assert not res.success and "no spare condition" in res.reason
    best = EpipoleEstimator(1, calibrated=True, options=EstimatorOptions(
        accept_ambiguous=True)).solve(sa, sd, PP, focal=CAM.fu, starts=[truth])
    assert best.success and estimate_error(best, truth) < 0.01
    # two objects: one spare condition, the same start vouched for
    two = EpipoleEstimator(2, calibrated=True).solve(
        exact_splines(SCENE, a), exact_splines(SCENE, d), PP, focal=CAM.fu, starts=[truth])
    assert two.success and two.dof == 2


@pytest.mark.parametrize("scene,phi", [
    ("one", -60.0), ("one", -20.0), ("one", -2.0), ("one", -0.2), ("one", 5.0),
    ("two", -50.0), ("two", -20.0), ("two", -2.0), ("two", -0.2),
])
def test_symmetric_recovers_exact_epipoles(scene, phi):
    a, d = circular_pose(math.radians(phi)), desired_pose()
    truth = inverse_displacements(CAM, a, d)
    assert truth[1] == pytest.approx(-truth[0], rel=1e-9)  # Eq. (4)
    sc = circular_scene() if scene == "one" else SCENE
    res = EpipoleEstimator(len(sc.objects), symmetric=True).solve(exact_splines(sc, a),
                                                                  exact_splines(sc, d), PP)
    assert res.success, res.reason
    assert estimate_error(res, truth) < 0.01
    assert res.rho_d == -res.rho_a and res.kappa == 1.0 and res.m_a == 0.0


# ---------------------------------------------------------------- the NLP at the truth
def nlp_at(variant, sa, sd, rho_a, rho_d, kappa_p, L):
    """Objective and constraints of the built default form at given epipoles.

    The tangency parameters are those of :func:`epiopt.tangents.tangent_parameters` (roots
    bracketed on the splines, not the NLP), ordered (upper, lower) in both views.
    """
    from epiopt.tangents import tangent_parameters

    nlp, lbx, ubx, lbg, ubg, layout = build_default(
        variant, tuple(s.n_ctrl for s in sa), tuple(s.n_ctrl for s in sd))
    fg = ca.Function("fg", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])
    s_a = np.concatenate([tangent_parameters(s, rho_a, PP).outer for s in sa])
    s_d = np.concatenate([tangent_parameters(s, rho_d, PP).outer for s in sd])
    t_a, t_d = math.atan(L * rho_a), math.atan(L * rho_d)
    head = [t_a] if variant == "symmetric" else [t_a, t_d, kappa_p]
    x = np.concatenate([head, s_a, s_d])
    p = np.concatenate([*(s.coefficients for s in sa), *(s.coefficients for s in sd),
                        [PP[0], PP[1], L, CAM.fu / L]])
    assert x.size == nlp["x"].numel() and np.all(np.isinf(lbx)) and np.all(np.isinf(ubx))
    assert layout["n_terms"] == 2 * len(sa) and np.all(lbg == 0) and np.all(ubg == 0)
    f, g = fg(x, p)
    return float(f), np.array(g, dtype=float).ravel()


@pytest.mark.parametrize("variant", ["general", "calibrated"])
def test_the_default_form_vanishes_at_the_true_epipoles_only(variant):
    a, d = circular_pose(math.radians(-35), 1.3), desired_pose()
    sa, sd = exact_splines(SCENE, a), exact_splines(SCENE, d)
    ra, rd = inverse_displacements(CAM, a, d)
    L = CAM.fu
    kappa_p = relative_configuration(a, d)["p"] * math.cos(math.atan(L * ra)) / math.cos(
        math.atan(L * rd))  # kappa' = p cos t_a / cos t_d (the module's docstring)
    f, g = nlp_at(variant, sa, sd, ra, rd, kappa_p, L)
    assert f < 1e-9
    assert np.abs(g).max() < 1e-8  # tangency, and for "calibrated" the label-scale equation
    assert g.size == 8 + (variant == "calibrated")
    # a wrong epipole (tangency still exact there): the label equations do not hold
    f_wrong, g_wrong = nlp_at(variant, sa, sd, ra * 1.3, rd, kappa_p, L)
    assert np.abs(g_wrong[:8]).max() < 1e-8 and f_wrong > 1e-4


def test_the_symmetric_form_vanishes_at_the_symmetric_epipoles():
    a, d = circular_pose(math.radians(-30)), desired_pose()  # on the circle: Eq. (4)
    sa, sd = exact_splines(SCENE, a), exact_splines(SCENE, d)
    ra, rd = inverse_displacements(CAM, a, d)
    assert rd == pytest.approx(-ra, rel=1e-9)
    f, g = nlp_at("symmetric", sa, sd, ra, rd, 1.0, CAM.fu)
    assert f < 1e-9 and np.abs(g).max() < 1e-8
    f_wrong, _ = nlp_at("symmetric", sa, sd, 1.2 * ra, -1.2 * ra, 1.0, CAM.fu)
    assert f_wrong > 1e-4
