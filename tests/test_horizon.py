"""The horizon row estimated from two views (epiopt.estimation.horizon) and its use in the loop.

Independent reference: the scene camera's own ``v0`` (the row the renderer and the exact
conics use), which the estimate must find from a given row that is wrong by pixels; the
sensitivity it protects against is measured against the exact epipoles
(:func:`epiopt.geometry.inverse_displacements`).
"""

from __future__ import annotations

import math

import pytest

from epiopt.errors import EstimationError, ScenarioError
from epiopt.estimation import EpipoleEstimator, EstimatorOptions
from epiopt.estimation.horizon import estimate_horizon, estimate_principal_column
from epiopt.geometry import inverse_displacements
from epiopt.measurement import ContourMeasurement
from epiopt.pipeline import ReferenceContours
from epiopt.scenario import load_scenario
from epiopt.simulation import simulate

RELAXED = EstimatorOptions(check_fit=False, accept_ambiguous=True, max_std_deg=math.inf)


@pytest.fixture(scope="module")
def first_frame():
    """The general experiment's first frame and desired view, exact conic contours."""
    sc = load_scenario("exp_general_motion")
    views = ReferenceContours(sc.scene, sc.params.desired, source="exact", n_ctrl=12)
    return sc, views.splines(sc.params.initial), views.splines_d


def _direction_errors(sc, res):
    cam = sc.camera
    exact = inverse_displacements(cam, sc.params.initial, sc.params.desired)
    return [abs(math.degrees(math.atan2(1, cam.fu * r) - math.atan2(1, cam.fu * x)))
            for r, x in zip((res.rho_a, res.rho_d), exact)]


def test_a_wrong_horizon_row_moves_the_general_estimate_by_degrees(first_frame):
    """Why the row matters: 2 px of v0 move the uncalibrated epipoles by more than 10 deg,
    2 px of u0 by less than 1 deg (a yaw of du / fu = 0.3 deg)."""
    sc, sa, sd = first_frame
    u0, v0 = sc.camera.principal_point
    est = EpipoleEstimator(2, n_ctrl=12, options=RELAXED)
    assert max(_direction_errors(sc, est.solve(sa, sd, (u0, v0)))) < 0.5
    assert max(_direction_errors(sc, est.solve(sa, sd, (u0 + 2, v0)))) < 1.0
    assert max(_direction_errors(sc, est.solve(sa, sd, (u0, v0 + 2)))) > 10.0


@pytest.mark.parametrize("dv", [3.0, -6.0])
def test_the_horizon_row_is_found_from_a_wrong_one(first_frame, dv):
    sc, sa, sd = first_frame
    cam = sc.camera
    u0, v0 = cam.principal_point
    est = EpipoleEstimator(2, calibrated=True, n_ctrl=12)
    h = estimate_horizon(est, sa, sd, (u0, v0 + dv), focal=cam.fu)
    assert h.success, h.reason
    assert h.v0_given == v0 + dv
    assert abs(h.v0 - v0) < 0.05
    assert 0 < h.std_px < 0.1 and abs(h.v0 - v0) < 5 * h.std_px
    assert h.chi2 < h.chi2_given and h.dof == 1
    d = h.to_dict()
    assert len(d["profile_v0"]) == len(d["profile_chi2"]) == len(h.profile) > 10
    # the epipoles at the estimated row are those of the true one
    res = EpipoleEstimator(2, calibrated=True, n_ctrl=12, options=RELAXED).solve(
        sa, sd, (u0, h.v0), focal=cam.fu)
    assert max(_direction_errors(sc, res)) < 0.05


def test_the_horizon_row_is_refused_without_redundancy(first_frame):
    """The general variant with two objects has one redundant condition, which the row
    would take: refused with a reason, the given row kept."""
    sc, sa, sd = first_frame
    u0, v0 = sc.camera.principal_point
    h = estimate_horizon(EpipoleEstimator(2, n_ctrl=12), sa, sd, (u0, v0 + 3))
    assert not h.success and "redundant" in h.reason
    assert h.v0 == v0 + 3 and math.isnan(h.std_px)


def test_a_search_that_does_not_reach_the_row_says_so(first_frame):
    sc, sa, sd = first_frame
    u0, v0 = sc.camera.principal_point
    est = EpipoleEstimator(2, calibrated=True, n_ctrl=12)
    h = estimate_horizon(est, sa, sd, (u0, v0 + 6), focal=sc.camera.fu, search_px=3)
    assert not h.success and "edge of the rows searched" in h.reason


@pytest.mark.parametrize("kwargs, match", [
    ({"principal_point": (160.0, math.nan)}, "finite"),
    ({"principal_point": "centre"}, "two numbers"),
    ({"search_px": 0.0}, "positive"),
    ({"step_px": -1.0}, "positive"),
])
def test_bad_horizon_input_is_refused(first_frame, kwargs, match):
    sc, sa, sd = first_frame
    args = {"principal_point": sc.camera.principal_point, **kwargs}
    with pytest.raises(EstimationError, match=match):
        estimate_horizon(EpipoleEstimator(2, calibrated=True, n_ctrl=12), sa, sd,
                         focal=sc.camera.fu, **args)


def test_the_loop_estimates_the_horizon_before_its_first_frame():
    sc = load_scenario("exp_general_motion").replace(
        measurement="contours", horizon="estimate", principal_point_error_v_px=4.0,
        principal_point_error_px=1.0, duration_s=0.8)
    res = simulate(sc, quiet=True)
    v0 = sc.camera.principal_point[1]
    assert res.horizon is not None and res.horizon["success"]
    assert res.horizon["v0_given"] == v0 + 4.0 and abs(res.horizon["v0"] - v0) < 0.05
    assert res.to_dict()["horizon"] == res.horizon
    assert any(e["kind"] == "horizon" and "from the first frame" in e["message"]
               for e in res.events)
    assert all(f.success for f in res.frames)
    # without it the key is absent (the loop's records as before)
    assert "horizon" not in simulate(sc.replace(horizon="given"), quiet=True).to_dict()


def test_the_horizon_needs_a_vision_measurement():
    sc = load_scenario("exp_general_motion").replace(measurement="ideal-sampled",
                                                     horizon="estimate", duration_s=0.8)
    with pytest.raises(ScenarioError, match="horizon"):
        simulate(sc, quiet=True)


def test_the_assumed_intrinsics_reach_the_pipeline():
    sc = load_scenario("exp_general_motion")
    cam = sc.camera
    m = ContourMeasurement(sc.scene, sc.params.desired, n_ctrl=12,
                           principal_point_error_px=1.5, principal_point_error_v_px=-2.0,
                           focal_error=0.1,
                           estimator_kwargs={"calibrated": True})
    assert m.principal_point == (cam.principal_point[0] + 1.5, cam.principal_point[1] - 2.0)
    assert m.focal == pytest.approx((1.1 * cam.fu, 1.1 * cam.fv))
    meas = m.measure(sc.params.initial)  # the calibrated estimator gets the focal length
    assert meas.success, meas.reason


@pytest.mark.parametrize("value", [-1.0, 1.0, 2.5, math.nan])
def test_a_focal_error_outside_minus_one_one_is_refused(value):
    with pytest.raises(ScenarioError, match="focal_error"):
        load_scenario("exp_general_motion").replace(focal_error=value)


def test_a_focal_error_scales_what_the_robot_assumes():
    """The tracker converts epipoles to directions with the focal length it assumes."""
    from epiopt.loop import _Run
    from epiopt.simulation import IntegratorOptions

    sc = load_scenario("exp_general_motion").replace(
        measurement="image", focal_error=-0.05, tracking="predict")
    run = _Run(sc, IntegratorOptions(), sampled=True)
    assert run.camera.fu == pytest.approx(0.95 * sc.camera.fu)
    assert run.true_camera == sc.camera
    assert run.track.fu == pytest.approx(0.95 * sc.camera.fu)  # its GoalTracker's
    ideal = _Run(sc.replace(measurement="ideal-sampled"), IntegratorOptions(), sampled=True)
    assert ideal.camera == sc.camera  # the exact epipoles: no assumed camera


# --- the principal column, on the circle (the symmetric variant) -------------------------

@pytest.fixture(scope="module")
def circle_frame():
    """The circular experiment's first frame (60 deg on the circle) and desired view,
    exact conic contours (24 control points: with the scenario's 12 the spline's own
    error, 0.05 px, moves the column by 0.13 px)."""
    sc = load_scenario("exp_circular_known")
    views = ReferenceContours(sc.scene, sc.params.desired, source="exact", n_ctrl=24)
    return sc, views.splines(sc.params.initial), views.splines_d


@pytest.mark.parametrize("du", [5.0, -4.0])
def test_the_principal_column_is_found_on_the_circle(circle_frame, du):
    """A shifted u0 breaks the mirror symmetry of the two pencils that Eq. (9) assumes: at
    the given column the symmetric estimate is degrees off (5 px: the wrong sign), at the
    estimated one (the camera's own u0 within 0.01 px) as accurate as at the true one."""
    sc, sa, sd = circle_frame
    cam = sc.camera
    u0, v0 = cam.principal_point
    est = EpipoleEstimator(1, symmetric=True, n_ctrl=24, options=RELAXED)
    assert max(_direction_errors(sc, est.solve(sa, sd, (u0 + du, v0)))) > 5.0
    h = estimate_principal_column(EpipoleEstimator(1, symmetric=True, n_ctrl=24), sa, sd,
                                  (u0 + du, v0))
    assert h.success, h.reason
    assert h.axis == "u" and h.u0_given == u0 + du and h.dof == 0
    assert abs(h.u0 - u0) < 0.01 and abs(h.u0 - u0) < 3 * h.std_px
    assert 0 < h.std_px < 0.05 and h.chi2 < h.chi2_given
    assert max(_direction_errors(sc, est.solve(sa, sd, (h.u0, v0)))) < 0.05
    d = h.to_dict()
    assert d["axis"] == "u" and d["u0"] == h.u0 and "v0" not in d
    assert len(d["profile_u0"]) == len(d["profile_chi2"]) == len(h.profile) > 10
    with pytest.raises(AttributeError, match="u0, not v0"):
        _ = h.v0


def test_the_principal_column_needs_the_symmetric_variant(circle_frame):
    """The general and calibrated variants take a shifted u0 for a yaw (see above)."""
    sc, sa, sd = circle_frame
    with pytest.raises(EstimationError, match="symmetric variant only"):
        estimate_principal_column(EpipoleEstimator(1, calibrated=True, n_ctrl=12), sa, sd,
                                  sc.camera.principal_point)
    with pytest.raises(ScenarioError, match="principal_column"):
        load_scenario("exp_general_motion").replace(principal_column="estimate")


def test_the_loop_estimates_the_principal_column_before_its_first_frame():
    """With u0 assumed 5 px right, the paper's circular loop at the given column turns
    away from the goal (the first estimate has the wrong sign); with the column estimated
    it turns toward it."""
    sc = load_scenario("exp_circular_known").replace(
        measurement="contours", principal_point_error_px=5.0, duration_s=4.0, n_ctrl=24)
    given = simulate(sc, quiet=True)
    res = simulate(sc.replace(principal_column="estimate"), quiet=True)
    u0 = sc.camera.principal_point[0]
    assert res.column is not None and res.column["success"]
    assert res.column["u0_given"] == u0 + 5.0 and abs(res.column["u0"] - u0) < 0.01
    assert res.to_dict()["principal_column"] == res.column
    assert any(e["kind"] == "principal_column" and "from the first frame" in e["message"]
               for e in res.events)
    start = given.position_errors[0]
    assert given.position_errors[-1] > start > res.position_errors[-1] + 0.01
    assert "principal_column" not in given.to_dict()
