"""The estimator (epiopt.estimation.estimator): starts, warm starts, failed results.

References: exact epipoles of :func:`epiopt.geometry.inverse_displacements` for exact
contours fitted by closed B-splines; the cold solve for the warm one.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from factories import desired_pose, estimate_error, estimation_scene, exact_splines, paper_camera

from epiopt.estimation import EpipoleEstimator, EstimationResult, EstimatorOptions
from epiopt.geometry import circular_pose, inverse_displacements
from epiopt.scene import Ellipsoid, Scene
from epiopt.tangents import conic_tangents

CAM = paper_camera()
PP = CAM.principal_point
SCENE = estimation_scene()


def test_a_start_at_infinity_converges(general_estimator):
    """rho = 0 (the epipole at infinity, the goal) is an ordinary start of the default form."""
    a, d = circular_pose(math.radians(-0.5)), desired_pose()
    truth = inverse_displacements(CAM, a, d)
    sa, sd = exact_splines(SCENE, a), exact_splines(SCENE, d)
    res = general_estimator.solve(sa, sd, PP, starts=[(0.0, 0.0)])
    assert len(res.starts) == 1 and res.starts[0].x0["rho_a"] == 0.0
    assert res.success and estimate_error(res, truth) < 0.01
    sym = EpipoleEstimator(2, symmetric=True).solve(sa, sd, PP, starts=[(0.0, 0.0)])
    assert sym.success and estimate_error(sym, truth) < 0.01


def test_warm_start_reproduces_the_cold_result(general_estimator):
    a, d = circular_pose(math.radians(-35), 1.3), desired_pose()
    sa, sd = exact_splines(SCENE, a), exact_splines(SCENE, d)
    cold = general_estimator.solve(sa, sd, PP)
    warm = general_estimator.solve(sa, sd, PP, warm_start=cold)
    assert warm.warm and warm.success and len(warm.starts) == 1
    assert warm.starts[0].x0["origin"] == "warm"
    assert warm.rho_a == pytest.approx(cold.rho_a, rel=1e-8)
    assert warm.rho_d == pytest.approx(cold.rho_d, rel=1e-8)
    assert warm.starts[0].iterations <= 3


def test_warm_start_tracks_a_moving_camera(general_estimator):
    d = desired_pose()
    sd = exact_splines(SCENE, d)
    prev = None
    for k, phi in enumerate(np.linspace(-30.0, -27.0, 5)):
        a = circular_pose(math.radians(phi), 1.3 - 0.02 * k)
        res = general_estimator.solve(exact_splines(SCENE, a), sd, PP, warm_start=prev)
        assert res.success
        assert res.warm == (prev is not None)
        assert estimate_error(res, inverse_displacements(CAM, a, d)) < 0.01
        prev = res


def test_warm_start_from_a_failed_result_falls_back_to_a_cold_solve(general_estimator):
    a, d = circular_pose(math.radians(-35), 1.3), desired_pose()
    sa, sd = exact_splines(SCENE, a), exact_splines(SCENE, d)
    failed = EstimationResult(rho_a=math.nan, rho_d=math.nan, kappa=math.nan,
                              objective=math.nan, success=False, reason="test")
    res = general_estimator.solve(sa, sd, PP, warm_start=failed)
    assert res.success and not res.warm
    assert "warm start not usable" in res.reason
    assert estimate_error(res, inverse_displacements(CAM, a, d)) < 0.01


def test_bad_situations_give_a_failed_result_with_a_reason(general_estimator, ellipsoid_views):
    sa, sd = ellipsoid_views
    # contours that do not correspond (objects matched in the wrong order)
    res = general_estimator.solve(sa[::-1], sd, PP)
    assert not res.success and "do not satisfy" in res.reason
    # IPOPT failing on every start
    res = EpipoleEstimator(2, options=EstimatorOptions(max_iter=1)).solve(sa, sd, PP)
    assert not res.success and "IPOPT failed on every start" in res.reason
    assert all(s.status == "Maximum_Iterations_Exceeded" for s in res.starts)
    # an epipole guess inside a contour: an object straddling the horizon
    tall = Scene(CAM, (Ellipsoid([-0.7, 0.45, 0.02], [0.06, 0.1, 0.12], yaw=0.4),
                       Ellipsoid([-0.8, 0.1, -0.3], [0.1, 0.06, 0.07], yaw=-0.3)))
    a, d = circular_pose(math.radians(-20), 1.2), desired_pose()
    ta, td = exact_splines(tall, a), exact_splines(tall, d)
    u_in = ta[0].centroid()[0] - PP[0]
    res = general_estimator.solve(ta, td, PP, starts=[(1.0 / u_in, 0.0)])
    assert not res.success and res.starts[0].status == "screened"
    assert "inside contour 0 of view a" in res.reason
    assert math.isnan(res.rho_a) and math.isnan(res.objective)


def test_identical_and_nearly_identical_views_are_refused(ellipsoid_views):
    """The same contours in both views (or moved by far less than their noise)."""
    from epiopt.contours import fit_closed_bspline
    from epiopt.estimation import EpipoleEstimator

    sa, _ = ellipsoid_views
    res = EpipoleEstimator(2).solve(sa, sa, PP)
    assert not res.success and "identical" in res.reason and res.minima == []
    # moved by 1e-6 px: still no measurable baseline
    shifted = [fit_closed_bspline(s.sample(400) + 1e-6, n_ctrl=s.n_ctrl) for s in sa]
    res = EpipoleEstimator(2).solve(sa, shifted, PP)
    assert not res.success and "identical" in res.reason


def test_symmetric_decode_gives_exactly_opposite_epipoles():
    """rho_d = -rho_a exactly in the symmetric variant, also for a solution angle whose
    two canonical-chart reductions (of t and of -t) differ in the last bit."""
    from epiopt.estimation.charts import canonical_t

    x0 = -2.7089023243087547
    assert float(canonical_t(-x0)) != -float(canonical_t(x0))  # the case of the test
    est = EpipoleEstimator(1, symmetric=True)
    prob = est._problem((12,), (12,))
    x = np.zeros(prob.n_x)
    x[0] = x0
    t_a, t_d, kappa, _, _ = est._decode(prob, None, x)
    assert t_d == -t_a and kappa == 1.0
    assert t_a == float(canonical_t(x0))


@pytest.mark.parametrize("form", ["nlp", "paper"])
def test_the_results_labels_are_those_of_its_tangency_points(form):
    """``tangents["labels_a"]`` against the labels of the tangency points evaluated by
    scipy (ClosedBSpline.evaluate) and against the exact conic's tangents' labels."""
    a, d = circular_pose(math.radians(-35), 1.3), desired_pose()
    sa, sd = exact_splines(SCENE, a), exact_splines(SCENE, d)
    est = EpipoleEstimator(2, method=form)
    cold = est.solve(sa, sd, PP)
    for res in (cold, est.solve(sa, sd, PP, warm_start=cold)):
        assert res.success
        for view, splines, rho in (("a", sa, res.rho_a), ("d", sd, res.rho_d)):
            s = res.tangents[view]
            x = np.stack([sp.evaluate(s[k]) for k, sp in enumerate(splines)]) - np.asarray(PP)
            ref = x[..., 1] / (1.0 - rho * x[..., 0])                  # eta = v / (1 - rho u)
            np.testing.assert_allclose(res.tangents[f"labels_{view}"], ref, rtol=1e-9,
                                       atol=1e-9)
            exact = [np.sort(conic_tangents(c.matrix, rho, PP).labels)
                     for c in SCENE.apparent_contours(a if view == "a" else d)]
            np.testing.assert_allclose(np.sort(res.tangents[f"labels_{view}"], axis=1), exact,
                                       atol=0.05)
