"""Tests of epiopt.estimation: the NLP epipole estimators of the paper's Section 4.

References used (none computed by the code under test):

* exact apparent contours: conics ``C = inv(P Q* P^T)`` of spheres and ellipsoids
  (:mod:`epiopt.scene`), sampled densely and fitted by closed B-splines with many
  control points;
* exact epipoles: :func:`epiopt.geometry.inverse_displacements`; the ratio
  ``p = r_act / r_des`` of Section 3.2: :func:`epiopt.geometry.relative_configuration`;
* exact epipolar tangents of a conic: :func:`epiopt.tangents.conic_tangents` (closed
  form, by another engineer);
* for the identifiability facts, exact conic tangents again (the objective evaluated on
  exact labels, not on the splines the estimator saw).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from factories import circular_scene, desired_pose, paper_camera

from epiopt.contours import fit_closed_bspline
from epiopt.errors import EpioptError, EstimationError
from epiopt.estimation import (
    BUILD_COUNTS,
    EpipoleEstimator,
    EstimationResult,
    EstimatorOptions,
    Prior,
)
from epiopt.estimation.problem import SOLVER_COUNTS
from epiopt.estimation.result import Minimum, implied_focal
from epiopt.estimation.selection import choose
from epiopt.estimation.tangency import ContourSet
from epiopt.geometry import (
    PlanarPose,
    circular_pose,
    inverse_displacements,
    relative_configuration,
)
from epiopt.scene import Ellipsoid, Scene, Sphere
from epiopt.tangents import conic_tangents

CAM = paper_camera()
PP = CAM.principal_point
N_CTRL = 48


def ellipsoid_scene() -> Scene:
    """Two yawed ellipsoids at different heights below the camera: two conditions each."""
    return Scene(CAM, (
        Ellipsoid([-0.65, 0.55, -0.35], [0.15, 0.07, 0.08], yaw=math.radians(-40)),
        Ellipsoid([-0.8, 0.2, -0.25], [0.06, 0.12, 0.07], yaw=math.radians(25)),
    ))


def sphere_scene() -> Scene:
    """Two spheres below the camera (about where the paper's football and ball lie)."""
    return Scene(CAM, (Sphere([-0.61, 0.51, -0.335], 0.09), Sphere([-0.75, 0.27, -0.33], 0.09)))


SCENE = ellipsoid_scene()


def splines(scene: Scene, pose: PlanarPose, n_ctrl: int = N_CTRL):
    """Splines fitted to 400 exact samples of every apparent contour."""
    vis = scene.visibility(pose)
    assert vis.ok, vis.problems  # a precondition of the test, not a check of the code
    return [fit_closed_bspline(c.sample(400), n_ctrl=n_ctrl)
            for c in scene.apparent_contours(pose)]


def baseline_error_deg(rho_est: float, rho_true: float) -> float:
    """Angle between estimated and true baseline directions (lines), degrees."""
    a = math.degrees(math.atan2(1.0, CAM.fu * rho_est))
    b = math.degrees(math.atan2(1.0, CAM.fu * rho_true))
    d = abs(a - b) % 180.0
    return min(d, 180.0 - d)


def error(res: EstimationResult, truth) -> float:
    return max(baseline_error_deg(res.rho_a, truth[0]), baseline_error_deg(res.rho_d, truth[1]))


def min_error(res: EstimationResult, truth) -> float:
    """Error of the best of the minima listed (is the truth among them?)."""
    return min(max(baseline_error_deg(m.rho_a, truth[0]), baseline_error_deg(m.rho_d, truth[1]))
               for m in res.minima)


@pytest.fixture(scope="module")
def general():
    return EpipoleEstimator(2)


# --------------------------------------------------------------------------- geometry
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


@pytest.mark.parametrize("phi,r", [(-60, 1.5), (-20, 1.2), (-10, 0.8), (15, 1.6)])
def test_implied_focal_of_the_true_label_scale_is_the_focal_length(phi, r):
    """implied_focal inverts |kappa| = sqrt((1 + fu^2 rho_a^2) / (1 + fu^2 rho_d^2)).

    Reference: the camera's fu; kappa from the labels of exact conic tangents at the true
    epipoles (not from any estimator).
    """
    a, d = circular_pose(math.radians(phi), r), desired_pose()
    ra, rd = inverse_displacements(CAM, a, d)
    ca_, cd_ = SCENE.apparent_contours(a)[0], SCENE.apparent_contours(d)[0]
    kappa = float(np.mean(conic_tangents(cd_.matrix, rd, PP).labels
                          / conic_tangents(ca_.matrix, ra, PP).labels))
    assert implied_focal(ra, rd, kappa) == pytest.approx(CAM.fu, rel=1e-6)
    assert implied_focal(ra, rd, -kappa) == pytest.approx(CAM.fu, rel=1e-6)  # |kappa|


def test_implied_focal_is_nan_when_undetermined_and_negative_when_imaginary():
    assert math.isnan(implied_focal(0.002, -0.002, 1.0))   # symmetric: any fu fits
    assert math.isnan(implied_focal(0.0, 0.0, 1.0))        # both epipoles at infinity
    assert math.isnan(implied_focal(math.nan, 0.0, 1.2))
    # kappa > 1 needs |rho_a| > kappa |rho_d|: the reverse has no real focal length
    f = implied_focal(0.001, 0.002, 1.5)
    assert f < 0 and f == pytest.approx(-math.sqrt(1.25 / (4e-6 * 2.25 - 1e-6)))


# --------------------------------------------------------------------------- recovery
@pytest.mark.parametrize("phi,r", [
    (-60, 1.5), (-30, 1.2), (-10, 0.8), (15, 1.6),  # both signs of theta
    (-1, 1.0), (-0.5, 1.0), (-2, 1.01),               # near the goal: rho ~ 0
])
def test_general_recovers_exact_epipoles(general, phi, r):
    a, d = circular_pose(math.radians(phi), r), desired_pose()
    truth = inverse_displacements(CAM, a, d)
    res = general.solve(splines(SCENE, a), splines(SCENE, d), PP, focal=CAM.fu)
    assert res.success, res.reason
    assert error(res, truth) < 0.01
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
    sa, sd = splines(SCENE, a), splines(SCENE, d)
    res = EpipoleEstimator(2, options=EstimatorOptions(kappa_sign=0)).solve(sa, sd, PP)
    assert res.success, res.reason
    assert error(res, truth) < 0.01
    assert res.kappa == pytest.approx(p, rel=1e-3)
    default = EpipoleEstimator(2).solve(sa, sd, PP)
    assert all(m.kappa > 0 for m in default.minima)
    assert not default.success or error(default, truth) > 0.01


@pytest.mark.parametrize("phi,r", [(-45, 1.4), (-15, 0.9)])
def test_calibrated_recovers_exact_epipoles(phi, r):
    a, d = circular_pose(math.radians(phi), r), desired_pose()
    truth = inverse_displacements(CAM, a, d)
    sa, sd = splines(SCENE, a), splines(SCENE, d)
    res = EpipoleEstimator(2, calibrated=True).solve(sa, sd, PP, focal=CAM.fu)
    assert res.success and res.variant == "calibrated"
    assert error(res, truth) < 0.01
    # one ellipsoid with the focal length: square, several exact roots; the truth is listed
    # (an ambiguous estimate is not a usable one: success is False, every candidate kept)
    one = EpipoleEstimator(1, calibrated=True).solve(sa[:1], sd[:1], PP, focal=CAM.fu)
    assert one.ambiguous and not one.success and len(one.candidates) >= 2
    assert min_error(one, truth) < 0.01


@pytest.mark.parametrize("scene,phi", [
    ("one", -60.0), ("one", -20.0), ("one", -2.0), ("one", -0.2), ("one", 5.0),
    ("two", -50.0), ("two", -20.0), ("two", -2.0), ("two", -0.2),
])
def test_symmetric_recovers_exact_epipoles(scene, phi):
    a, d = circular_pose(math.radians(phi)), desired_pose()
    truth = inverse_displacements(CAM, a, d)
    assert truth[1] == pytest.approx(-truth[0], rel=1e-9)  # Eq. (4)
    sc = circular_scene() if scene == "one" else SCENE
    res = EpipoleEstimator(len(sc.objects), symmetric=True).solve(splines(sc, a),
                                                                  splines(sc, d), PP)
    assert res.success, res.reason
    assert error(res, truth) < 0.01
    assert res.rho_d == -res.rho_a and res.kappa == 1.0 and res.m_a == 0.0


def test_a_start_at_infinity_converges(general):
    """rho = 0 (the epipole at infinity, the goal) is an ordinary start of the default form."""
    a, d = circular_pose(math.radians(-0.5)), desired_pose()
    truth = inverse_displacements(CAM, a, d)
    sa, sd = splines(SCENE, a), splines(SCENE, d)
    res = general.solve(sa, sd, PP, starts=[(0.0, 0.0)])
    assert len(res.starts) == 1 and res.starts[0].x0["rho_a"] == 0.0
    assert res.success and error(res, truth) < 0.01
    sym = EpipoleEstimator(2, symmetric=True).solve(sa, sd, PP, starts=[(0.0, 0.0)])
    assert sym.success and error(sym, truth) < 0.01


def test_paper_forms_recover_the_same_epipoles_away_from_the_goal(general):
    d = desired_pose()
    a = circular_pose(math.radians(-30))
    truth = inverse_displacements(CAM, a, d)
    sa, sd = splines(SCENE, a), splines(SCENE, d)
    eq9 = EpipoleEstimator(2, method="paper", symmetric=True).solve(sa, sd, PP)
    assert eq9.success and eq9.method == "paper" and error(eq9, truth) < 0.01
    a = circular_pose(math.radians(-30), 1.3)
    truth = inverse_displacements(CAM, a, d)
    sa, sd = splines(SCENE, a), splines(SCENE, d)
    eq11 = EpipoleEstimator(2, method="paper").solve(sa, sd, PP)
    default = general.solve(sa, sd, PP)
    assert eq11.success and error(eq11, truth) < 0.01
    assert error(eq11, (default.rho_a, default.rho_d)) < 0.01
    assert eq11.kappa == pytest.approx(default.kappa, rel=1e-3)


# --------------------------------------------------------------------------- warm start
def test_warm_start_reproduces_the_cold_result(general):
    a, d = circular_pose(math.radians(-35), 1.3), desired_pose()
    sa, sd = splines(SCENE, a), splines(SCENE, d)
    cold = general.solve(sa, sd, PP)
    warm = general.solve(sa, sd, PP, warm_start=cold)
    assert warm.warm and warm.success and len(warm.starts) == 1
    assert warm.starts[0].x0["origin"] == "warm"
    assert warm.rho_a == pytest.approx(cold.rho_a, rel=1e-8)
    assert warm.rho_d == pytest.approx(cold.rho_d, rel=1e-8)
    assert warm.starts[0].iterations <= 3


def test_warm_start_tracks_a_moving_camera(general):
    d = desired_pose()
    sd = splines(SCENE, d)
    prev = None
    for k, phi in enumerate(np.linspace(-30.0, -27.0, 5)):
        a = circular_pose(math.radians(phi), 1.3 - 0.02 * k)
        res = general.solve(splines(SCENE, a), sd, PP, warm_start=prev)
        assert res.success
        assert res.warm == (prev is not None)
        assert error(res, inverse_displacements(CAM, a, d)) < 0.01
        prev = res


def test_warm_start_from_a_failed_result_falls_back_to_a_cold_solve(general):
    a, d = circular_pose(math.radians(-35), 1.3), desired_pose()
    sa, sd = splines(SCENE, a), splines(SCENE, d)
    failed = EstimationResult(rho_a=math.nan, rho_d=math.nan, kappa=math.nan,
                              objective=math.nan, success=False, reason="test")
    res = general.solve(sa, sd, PP, warm_start=failed)
    assert res.success and not res.warm
    assert "warm start not usable" in res.reason
    assert error(res, inverse_displacements(CAM, a, d)) < 0.01


# --------------------------------------------------------------------------- refusals
def test_under_determined_requests_are_refused():
    with pytest.raises(EstimationError, match="under-determined"):
        EpipoleEstimator(1)
    with pytest.raises(EstimationError, match="focal length"):
        EpipoleEstimator(2, method="paper", calibrated=True)
    EpipoleEstimator(1, calibrated=True)  # square, allowed (ambiguity is reported)
    EpipoleEstimator(1, symmetric=True)

    # spheres centred at the camera's height: contours symmetric about the horizon
    level = Scene(CAM, (Sphere([-0.7, 0.45, 0.0], 0.08), Sphere([-0.8, 0.15, 0.0], 0.08)))
    a, d = circular_pose(math.radians(-30)), desired_pose()
    sa, sd = splines(level, a), splines(level, d)
    with pytest.raises(EstimationError, match="symmetric about the horizon"):
        EpipoleEstimator(2).solve(sa, sd, PP)
    with pytest.raises(EstimationError, match="symmetric about the horizon"):
        EpipoleEstimator(1, calibrated=True).solve(sa[:1], sd[:1], PP, focal=CAM.fu)
    res = EpipoleEstimator(1, symmetric=True).solve(sa[:1], sd[:1], PP)  # one equation left
    # square: here a second exact root exists, reported as ambiguity (not a usable estimate)
    assert res.ambiguous and not res.success
    assert min_error(res, inverse_displacements(CAM, a, d)) < 0.01


@pytest.fixture(scope="module")
def views():
    a, d = circular_pose(math.radians(-30), 1.3), desired_pose()
    return splines(SCENE, a), splines(SCENE, d)


def test_malformed_input_raises_clear_errors(general, views):
    sa, sd = views
    pts = sa[0].sample(100)
    nan = pts.copy()
    nan[5, 1] = np.nan
    cases = [
        (([nan, sa[1]], sd, PP), {}, "NaN"),
        (([np.empty((0, 2)), sa[1]], sd, PP), {}, "empty"),
        (([], sd, PP), {}, "no contours"),
        ((sa, sd[:1], PP), {}, "different numbers"),
        ((sa, sd, (np.nan, 120.0)), {}, "principal_point"),
        ((sa, sd, PP), {"image_shapes": ((240, 320), (480, 640))}, "different sizes"),
        ((sa, sd, PP), {"prior": "previous"}, "Prior"),
    ]
    for args, kw, match in cases:
        with pytest.raises(EstimationError, match=match):
            general.solve(*args, **kw)
    with pytest.raises(EstimationError, match="built for 2 object"):
        EpipoleEstimator(2).solve(sa + sa[:1], sd + sd[:1], PP)
    with pytest.raises(EstimationError, match="focal"):
        EpipoleEstimator(2, calibrated=True).solve(sa, sd, PP)
    with pytest.raises(EstimationError, match="method"):
        EpipoleEstimator(2, method="simplex")
    # every error is an EpioptError (a ValueError), never a CasADi RuntimeError
    assert issubclass(EstimationError, EpioptError) and issubclass(EstimationError, ValueError)


def test_point_contours_are_fitted(general, views):
    """Point arrays are fitted with the package's default rule (0.02 px RMS target).

    The tolerance is loose on purpose: with two objects a 0.02 px contour error moves
    the epipoles by tenths of a degree (the estimate's sensitivity, not an error here).
    """
    sa, sd = views
    res = general.solve([s.sample(300) for s in sa], [s.sample(300) for s in sd], PP)
    ref = general.solve(sa, sd, PP)
    assert res.success
    assert error(res, (ref.rho_a, ref.rho_d)) < 1.0


def test_bad_situations_give_a_failed_result_with_a_reason(general, views):
    sa, sd = views
    # contours that do not correspond (objects matched in the wrong order)
    res = general.solve(sa[::-1], sd, PP)
    assert not res.success and "do not satisfy" in res.reason
    # IPOPT failing on every start
    res = EpipoleEstimator(2, options=EstimatorOptions(max_iter=1)).solve(sa, sd, PP)
    assert not res.success and "IPOPT failed on every start" in res.reason
    assert all(s.status == "Maximum_Iterations_Exceeded" for s in res.starts)
    # an epipole guess inside a contour: an object straddling the horizon
    tall = Scene(CAM, (Ellipsoid([-0.7, 0.45, 0.02], [0.06, 0.1, 0.12], yaw=0.4),
                       Ellipsoid([-0.8, 0.1, -0.3], [0.1, 0.06, 0.07], yaw=-0.3)))
    a, d = circular_pose(math.radians(-20), 1.2), desired_pose()
    ta, td = splines(tall, a), splines(tall, d)
    u_in = ta[0].centroid()[0] - PP[0]
    res = general.solve(ta, td, PP, starts=[(1.0 / u_in, 0.0)])
    assert not res.success and res.starts[0].status == "screened"
    assert "inside contour 0 of view a" in res.reason
    assert math.isnan(res.rho_a) and math.isnan(res.objective)


# --------------------------------------------------------------------------- structure
def test_the_nlp_is_built_once_per_structure(views):
    sa, sd = views
    n = 40  # a structure no other test uses
    sa = [fit_closed_bspline(s.sample(400), n_ctrl=n) for s in sa]
    sd = [fit_closed_bspline(s.sample(400), n_ctrl=n) for s in sd]
    before, solvers = BUILD_COUNTS["nlp"], SOLVER_COUNTS[("nlp", "cold")]
    est = EpipoleEstimator(2, n_ctrl=n)
    assert BUILD_COUNTS["nlp"] == before + 1
    first = est.solve(sa, sd, PP)
    for _ in range(2):
        est.solve(sa, sd, PP)
    est.solve(sa, sd, PP, warm_start=first)
    EpipoleEstimator(2).solve(sa, sd, PP)  # another estimator, same structure
    assert BUILD_COUNTS["nlp"] == before + 1
    assert SOLVER_COUNTS[("nlp", "cold")] == solvers + 1


def test_result_fields_and_json(general, views):
    sa, sd = views
    res = general.solve(sa, sd, PP)
    out = json.loads(json.dumps(res.to_dict()))
    assert out["success"] is True and out["method"] == "nlp"
    assert out["e_a"][0] == pytest.approx(PP[0] + 1.0 / res.rho_a)
    assert out["e_a"][1] == pytest.approx(PP[1])
    assert len(out["starts"]) == len(res.starts) >= 1
    assert {"x0", "status", "iterations", "objective", "time_s"} <= set(out["starts"][0])
    assert res.tangents["a"].shape == (2, 2) and res.tangents["labels_d"].shape == (2, 2)
    assert res.time_s > 0 and res.n_starts_run >= 1
    # at infinity: no pixel position, infinite displacement, JSON null
    inf = EstimationResult(rho_a=0.0, rho_d=-0.0, kappa=1.0, objective=0.0, success=True)
    assert inf.e_a is None and math.isinf(inf.de_a) and inf.de_d == -math.inf
    assert json.loads(json.dumps(inf.to_dict()))["de_a"] is None


def test_a_failed_result_reports_the_best_rejected_minimum():
    m = Minimum(1e-3, -2e-3, 0.9, 0.5, [0], (10.0, 20.0))
    res = EstimationResult.failed("too large", [m, Minimum(0.0, 0.0, 1.0, 0.7, [1])],
                                  method="grid", scale=400.0)
    assert not res.success and res.reason == "too large" and len(res.minima) == 2
    assert (res.rho_a, res.rho_d, res.kappa, res.objective) == (1e-3, -2e-3, 0.9, 0.5)
    assert res.method == "grid" and res.scale == 400.0
    none = EstimationResult.failed("nothing", [])
    assert not none.success and none.minima == []
    assert all(math.isnan(v) for v in (none.rho_a, none.rho_d, none.kappa, none.objective))


def test_tangency_points_are_exact_outer_tangents(general, views):
    """The tangency points found are the exact conic tangency points at the estimate."""
    a, d = circular_pose(math.radians(-30), 1.3), desired_pose()
    sa, sd = views
    res = general.solve(sa, sd, PP)
    for view, conics, spl, rho in (("a", SCENE.apparent_contours(a), sa, res.rho_a),
                                   ("d", SCENE.apparent_contours(d), sd, res.rho_d)):
        for k, (conic, sp) in enumerate(zip(conics, spl, strict=True)):
            exact = conic_tangents(conic.matrix, rho, PP).points
            found = sp.evaluate(res.tangents[view][k])
            dist = np.min(np.hypot(*(found[:, None, :] - exact[None, :, :]).transpose(2, 0, 1)),
                          axis=1)
            assert np.all(dist < 0.05), (view, k, dist)


def test_contour_set_evaluates_the_same_curves(views):
    sa, sd = views
    cs = ContourSet(sa, sd, [s.sample(32) for s in sa], [s.sample(32) for s in sd], PP, 320.0)
    rng = np.random.default_rng(0)
    c = np.repeat(np.arange(4), 3)
    s = rng.uniform(-1.0, 2.0, c.size)
    jet = cs.jet(c, s)
    for i, (ci, si) in enumerate(zip(c, s, strict=True)):
        sp = (sa + sd)[ci]
        np.testing.assert_allclose(jet[0][i] * 320.0 + PP, sp.evaluate(si), atol=1e-9)
        np.testing.assert_allclose(jet[1][i] * 320.0, sp.evaluate(si, 1), rtol=1e-9, atol=1e-7)
        np.testing.assert_allclose(jet[2][i] * 320.0, sp.evaluate(si, 2), rtol=1e-9, atol=1e-5)


# --------------------------------------------------------------------------- ambiguity
def _exact_objective(scene, a, d, rho_a, rho_d):
    """1 - |cos| of the angle between exact label vectors (kappa eliminated)."""
    la = np.concatenate([conic_tangents(c.matrix, rho_a, PP).labels
                         for c in scene.apparent_contours(a)])
    ld = np.concatenate([conic_tangents(c.matrix, rho_d, PP).labels
                         for c in scene.apparent_contours(d)])
    return 1.0 - abs(la @ ld) / (np.linalg.norm(la) * np.linalg.norm(ld))


def test_two_spheres_have_two_exact_solutions_reported_as_ambiguity(general):
    """A sphere gives one condition, so two spheres leave a second exact solution.

    Both minima found are exact solutions of the label equations for the exact conics
    (not an artefact of the splines); the result says so, and a prior chooses.
    """
    scene = sphere_scene()
    a, d = circular_pose(math.radians(-40), 1.3), desired_pose()
    truth = inverse_displacements(CAM, a, d)
    sa, sd = splines(scene, a), splines(scene, d)
    res = general.solve(sa, sd, PP)
    assert not res.success and res.ambiguous and "ambiguous" in res.reason
    assert len(res.minima) >= 2 and len(res.candidates) >= 2
    assert min_error(res, truth) < 0.01
    wrong = [m for m in res.minima if max(baseline_error_deg(m.rho_a, truth[0]),
                                          baseline_error_deg(m.rho_d, truth[1])) > 5]
    assert wrong
    assert _exact_objective(scene, a, d, wrong[0].rho_a, wrong[0].rho_d) < 1e-12
    near_truth = (truth[0] * 1.05, truth[1] * 1.05)
    chosen = general.solve(sa, sd, PP, prior=Prior(previous=near_truth))
    assert chosen.chosen_by == "prior: previous" and error(chosen, truth) < 0.01
    # calibration adds nothing for spheres: the same second solution
    cal = EpipoleEstimator(2, calibrated=True).solve(sa, sd, PP, focal=CAM.fu)
    assert cal.ambiguous and not cal.success and min_error(cal, truth) < 0.01


def test_one_sphere_with_known_focal_length_is_a_continuum():
    scene = Scene(CAM, (Sphere([-0.7, 0.4, -0.3], 0.1),))
    a, d = circular_pose(math.radians(-30), 1.3), desired_pose()
    res = EpipoleEstimator(1, calibrated=True).solve(splines(scene, a), splines(scene, d), PP,
                                                     focal=CAM.fu)
    assert res.ambiguous and len(res.minima) >= 3
    for m in res.minima[:3]:
        assert m.objective < 1e-12
        assert _exact_objective(scene, a, d, m.rho_a, m.rho_d) < 1e-10


def test_choose_applies_the_prior():
    L = 400.0

    def minimum(ra, rd, f):
        m = Minimum(ra, rd, 1.0, f)
        m.psi_deg = (math.degrees(math.atan2(1, L * ra)), math.degrees(math.atan2(1, L * rd)))
        return m

    ms = [minimum(0.002, 0.001, 1e-14), minimum(-0.001, 0.003, 2e-14),
          minimum(0.0021, -0.0020, 5e-14), minimum(0.01, 0.0, 1e-6)]
    kw = dict(ambiguity_factor=10.0, floor=1e-12, max_objective=1e-4)
    c = choose(ms, None, L, **kw)
    assert c.minimum is ms[0] and c.ambiguous and c.chosen_by == "objective"
    c = choose(ms, Prior(theta_sign=-1), L, **kw)        # m_s = rho_a - rho_d < 0
    assert c.minimum is ms[1] and not c.ambiguous
    c = choose(ms, Prior(near_symmetric=True), L, **kw)  # rho_d ~ -rho_a
    assert c.minimum is ms[2] and c.ambiguous
    c = choose(ms, Prior(previous=(0.0095, 0.0)), L, **kw)
    assert c.minimum is not ms[3]                        # not eligible: 1e-6 > 10 x floor
    assert choose(ms[3:], None, L, **kw).ambiguous is False
    assert choose([], None, L, **kw).minimum is None
    with pytest.raises(EstimationError):
        Prior(theta_sign=2)


def test_choose_discards_imaginary_focal_lengths_and_applies_a_focal_range():
    L = 400.0

    def minimum(ra, rd, kappa, f):
        m = Minimum(ra, rd, kappa, f)
        m.psi_deg = (math.degrees(math.atan2(1, L * ra)), math.degrees(math.atan2(1, L * rd)))
        return m

    kw = dict(ambiguity_factor=10.0, floor=1e-12, max_objective=1e-4)
    imaginary = minimum(0.001, 0.002, 1.5, 1e-12)            # best objective, fu^2 < 0
    real = minimum(0.004, 0.002, math.sqrt((1 + 0.16**2 * 16) / (1 + 0.16**2 * 4)), 1e-9)
    assert real.focal_implied == pytest.approx(160.0)
    c = choose([imaginary, real], None, L, **kw)
    assert c.minimum is real and not c.ambiguous and "imaginary" in c.note
    c = choose([imaginary], None, L, **kw)                    # nothing better: kept
    assert c.minimum is imaginary
    c = choose([imaginary, real], Prior(focal_range=(300, 500)), L, **kw)
    assert c.minimum is None and "focal length in the prior's range" in c.note
    c = choose([imaginary, real], Prior(focal_range=(100, 200)), L, **kw)
    assert c.minimum is real
    undetermined = minimum(0.002, -0.002, 1.0, 1e-10)       # symmetric: kept by the range
    assert choose([undetermined], Prior(focal_range=(300, 500)), L, **kw).minimum \
        is undetermined
    for bad in [(500, 300), (0, 10), (1, math.inf), "wide", (1, 2, 3)]:
        with pytest.raises(EstimationError, match="focal_range"):
            Prior(focal_range=bad)
