"""Closed-loop simulation (epiopt.simulation) against closed forms and second methods.

The measurement models are tested in test_measurement.py, the records of a run in
test_records.py, its drawings in test_plotting_servo.py and the ``epiopt simulate``
command in test_commands_simulate.py.

Independent references:

* known radius, on the circle: ``theta_dot = -lambda tan(theta/2) / fu`` (Eq. (16) with
  ``1/w = tan(theta/2)/fu``), solved in closed form: ``sin(theta/2) = sin(theta0/2)
  exp(-lambda t / (2 fu))``; under a zero-order hold the exact recursion
  ``phi_{k+1} = phi_k + T lambda tan(theta_k/2) / fu``;
* translation: ``r_act_dot = -lambda_t sign(m_s) m_a`` with the closed form of ``m_a``,
  integrated by scipy's ``solve_ivp``; the switch point solved from
  ``(p - 1/p) / (p + 1/p - 2 cos theta) = switch_tol``;
* the ideal continuous loop against the sampled loop at a high frame rate;
* the exact epipoles each frame record carries against the projection of the other
  camera centre by the 3x4 camera matrix (a second route to Eq. (8));
* every stop rule's :class:`~epiopt.simulation.StopKind` from a start built to fire it.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from factories import ConstantMeasurement, FlakyMeasurement, unknown_radius
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from epiopt import Camera, PlanarPose, ScenarioError
from epiopt import geometry as g
from epiopt import simulation as sim
from epiopt.control import ControlParams
from epiopt.scenario import PAPER_LOOP, Scenario, ServoParams, load_scenario, scenario_from_dict
from epiopt.scene import load_scene
from epiopt.simulation import Frame, StopKind, simulate

DESIRED = g.circular_pose(0.0)  # (1, 0) looking at the origin
PIXEL_CAMERA = Camera(300.0, 300.0, 160.0, 120.0)


def assert_finite(result):
    assert np.all(np.isfinite(result.poses)) and np.all(np.isfinite(result.times))
    assert np.all(np.diff(result.times) >= 0)


# ---------------------------------------------------------------- accuracy (Fig. 11)

@pytest.mark.parametrize("side", [1, -1])
@pytest.mark.parametrize("r_hat0", [0.1, 1.0, 2.0, 3.0])
def test_fig11_unknown_radius_reaches_the_goal_from_both_sides(side, r_hat0):
    res = simulate(unknown_radius(60.0 * side, r_hat0))
    assert res.converged and res.success, res.reason
    assert res.position_error_m <= 1e-4
    assert res.orientation_error_deg <= 0.01
    assert res.states[-1, 0] == pytest.approx(1.0, abs=1e-4)  # r_hat -> r
    assert res.phase_switch_s == 0.0  # the start is on the circle: m_a = 0
    assert_finite(res)
    assert res.stop_kind is StopKind.COMPLETED  # the duration was reached


def test_exact_radius_estimate_keeps_the_camera_on_the_circle():
    res = simulate(unknown_radius(60.0, 1.0, duration_s=40.0))
    assert np.max(np.abs(np.hypot(res.poses[:, 0], res.poses[:, 1]) - 1.0)) < 1e-8
    # and looking at the centre (Eq. (14): alpha = phi + pi)
    phi = np.arctan2(res.poses[:, 1], res.poses[:, 0])
    assert np.max(np.abs(np.angle(np.exp(1j * (res.poses[:, 2] - phi - np.pi))))) < 1e-8


# ---------------------------------------------------------------- known radius (Eq. (16))

def test_known_radius_matches_the_closed_form_solution():
    lam, fu, theta0 = 20.0, 300.0, math.radians(60.0)
    params = ServoParams(initial=g.circular_pose(-theta0), desired=DESIRED, duration_s=30.0,
                         control=ControlParams(radius=1.0, lambda_=lam))
    res = simulate(Scenario(params, PIXEL_CAMERA))
    theta = -np.arctan2(res.poses[:, 1], res.poses[:, 0])  # phi_d - phi, phi_d = 0
    ref = 2 * np.arcsin(math.sin(theta0 / 2) * np.exp(-lam * res.times / (2 * fu)))
    np.testing.assert_allclose(theta, ref, atol=1e-7)
    assert np.max(np.abs(np.hypot(res.poses[:, 0], res.poses[:, 1]) - 1.0)) < 1e-8


def test_zero_order_hold_matches_the_exact_recursion():
    lam, fu, T = 20.0, 300.0, 0.4
    params = ServoParams(initial=g.circular_pose(-1.0), desired=DESIRED, duration_s=8.0,
                         control=ControlParams(radius=1.0, lambda_=lam),
                         measurement="ideal-sampled", frame_rate_hz=1 / T)
    res = simulate(Scenario(params, PIXEL_CAMERA), **PAPER_LOOP)
    phi, ref = -1.0, []
    for _ in res.frames:
        ref.append(phi)
        phi += T * lam * math.tan((0.0 - phi) / 2) / fu  # rate held for one frame
    frame_phi = [math.atan2(f.pose.y, f.pose.x) for f in res.frames]
    np.testing.assert_allclose(frame_phi, ref, atol=1e-9)
    assert len(res.frames) == 21


def test_pi_variant_matches_its_linearisation():
    """Near the goal theta'' + (lambda/2) theta' + (lambda_i/2) theta = 0 (fu = 1): the
    critically damped gain lambda_i = lambda^2 / 8 gives, with theta(0) = theta0,
    theta'(0) = -(lambda/2) theta0: theta = theta0 (1 - a t) exp(-a t), a = lambda/4."""
    lam = 1.0
    lam_i = lam**2 / 8
    theta0 = 1e-3  # small: the linearisation tan(theta/2) = theta/2 holds
    params = ServoParams(initial=g.circular_pose(-theta0), desired=DESIRED, duration_s=40.0,
                         control=ControlParams(radius=1.0, lambda_=lam, lambda_i=lam_i,
                                               skip_translation=True))
    res = simulate(params, options=sim.IntegratorOptions(abstol=1e-14, reltol=1e-13))
    theta = -np.arctan2(res.poses[:, 1], res.poses[:, 0])
    a = lam / 4
    # up to the crossing of the goal at t = 1/a (the integral overshoots: the path passes
    # through the goal pose itself, where the epipoles are 0/0)
    early = res.times <= 3.5
    ref = theta0 * (1 - a * res.times) * np.exp(-a * res.times)
    np.testing.assert_allclose(theta[early], ref[early], rtol=0, atol=1e-9)
    assert res.converged


# ---------------------------------------------------------------- translation (Eq. (13))

@pytest.mark.parametrize("side", [1, -1])
@pytest.mark.parametrize("distance", [2.0, 0.6])
def test_translation_matches_an_independent_integration(side, distance):
    theta, lam, fu = side * math.radians(60.0), 1.0, 1.0
    params = ServoParams(initial=g.circular_pose(-theta, distance), desired=DESIRED,
                         duration_s=3.0, output_rate_hz=10.0,
                         control=ControlParams(lambda_t=lam, switch_tol=1e-12))
    res = simulate(params)
    assert set(res.phases) == {"translation"}
    # r_act_dot = -v, v = lambda_t sign(m_s) m_a, m_a = (p - 1/p) / (fu sin theta), r_des = 1
    ref = solve_ivp(lambda t, r: [-lam * (r[0] - 1 / r[0]) / (fu * abs(math.sin(theta)))],
                    (0, 3.0), [distance], t_eval=res.times, rtol=1e-11, atol=1e-12)
    r_act = np.hypot(res.poses[:, 0], res.poses[:, 1])
    np.testing.assert_allclose(r_act, ref.y[0], atol=1e-7)
    # the robot stays on its initial optical axis, with its heading
    np.testing.assert_allclose(res.poses[:, 2], res.poses[0, 2], atol=1e-12)
    assert np.max(np.abs(np.arctan2(res.poses[:, 1], res.poses[:, 0]) + theta)) < 1e-9


def test_phase_switch_happens_where_the_stated_condition_is_met():
    theta, tol = math.radians(60.0), 1e-2
    params = ServoParams(initial=g.circular_pose(-theta, 2.0), desired=DESIRED,
                         duration_s=20.0, control=ControlParams(lambda_t=1.0, switch_tol=tol))
    res = simulate(params)
    assert res.phase_switch_s is not None and 0 < res.phase_switch_s < 20
    k = res.phases.index("circular_unknown")
    c = math.cos(theta)
    p_switch = brentq(lambda p: (p - 1 / p) / (p + 1 / p - 2 * c) - tol, 1.0, 2.0)
    assert math.hypot(*res.poses[k, :2]) == pytest.approx(p_switch, abs=1e-8)
    assert res.times[k] == pytest.approx(res.phase_switch_s)


def test_general_planar_motion_from_both_sides():
    for side in (1, -1):
        params = ServoParams(initial=g.circular_pose(-side * math.radians(60.0), 2.0),
                             desired=DESIRED, duration_s=200.0, output_rate_hz=1.0,
                             control=ControlParams(lambda_t=1.0, r_hat0=3.0, switch_tol=1e-6),
                             tol_position_m=1e-4, tol_heading_deg=0.01)
        res = simulate(params)
        assert res.converged, res.reason
        assert res.phases[0] == "translation" and res.phases[-1] == "circular_unknown"


# ---------------------------------------------------------------- sampled loop

def test_sampled_loop_approaches_the_continuous_loop_as_the_frame_rate_grows():
    base = unknown_radius(60.0, 2.0, duration_s=10.0, output_rate_hz=10.0)
    cont = simulate(base)
    errors = []
    for rate in (5.0, 50.0):
        samp = simulate(base.replace(measurement="ideal-sampled", frame_rate_hz=rate),
                        sign_eps=0.0)
        errors.append(np.max(np.abs(samp.poses[-1, :2] - cont.poses[-1, :2])))
    assert errors[1] < 1e-2
    assert errors[1] < errors[0] / 5  # first-order convergence in the frame period


def test_sampled_loop_at_the_paper_frame_rate_converges():
    res = simulate(unknown_radius(60.0, 3.0, measurement="ideal-sampled", frame_rate_hz=2.5),
                   **PAPER_LOOP)
    assert res.converged, res.reason
    assert len(res.frames) == 376 and res.to_dict()["frames"] == 376


def test_exact_sign_under_a_zero_order_hold_is_reported_not_hidden():
    res = simulate(unknown_radius(60.0, 2.0, measurement="ideal-sampled"), sign_eps=0.0,
                   **PAPER_LOOP)
    assert not res.converged
    assert_finite(res)
    assert res.reason


def test_latency_holds_the_robot_until_the_first_command():
    params = unknown_radius(60.0, 2.0, measurement="ideal-sampled", latency_s=0.3)
    res = simulate(params)
    before = res.times < 0.3 - 1e-9
    still = np.broadcast_to(res.poses[0], (before.sum(), 3))
    np.testing.assert_array_equal(res.poses[before], still)
    assert np.all(res.controls[before] == 0)
    assert res.converged, res.reason


def test_noise_and_principal_point_error():
    params = ServoParams(initial=g.circular_pose(-1.0), desired=DESIRED, duration_s=250.0,
                         control=ControlParams(radius=1.0, lambda_=20.0,
                                               skip_translation=True),
                         measurement="ideal-sampled", principal_point_error_px=5.0,
                         tol_position_m=2e-3, tol_heading_deg=0.2)
    res = simulate(Scenario(params, PIXEL_CAMERA), **PAPER_LOOP)
    assert res.converged, res.reason  # the error does not move the goal (rho = 0 there)
    noisy = Scenario(params.replace(principal_point_error_px=0.0, pixel_noise_px=0.5, seed=3),
                     PIXEL_CAMERA)
    a, b = simulate(noisy, **PAPER_LOOP), simulate(noisy, **PAPER_LOOP)
    np.testing.assert_array_equal(a.poses, b.poses)  # seeded
    assert a.position_error_m < 0.02


def test_saturation_limits_the_commanded_velocity():
    params = ServoParams(initial=g.circular_pose(-1.0, 2.0), desired=DESIRED, duration_s=20.0,
                         control=ControlParams(lambda_t=30.0, v_max=0.05, omega_max=0.02))
    res = simulate(Scenario(params, PIXEL_CAMERA))
    assert np.max(np.hypot(res.controls[:, 0], res.controls[:, 1])) <= 0.05 + 1e-9
    assert np.max(np.abs(res.controls[:, 2])) <= 0.02 + 1e-9
    step = np.hypot(*np.diff(res.poses[:, :2], axis=0).T) / np.diff(res.times)
    assert np.max(step) <= 0.05 + 1e-6


# ---------------------------------------------------------------- bad situations


def test_one_failed_frame_holds_the_command_and_is_reported():
    params = unknown_radius(60.0, 2.0, measurement="ideal-sampled")
    unit = Camera(1.0, 1.0, 0.0, 0.0)
    res = simulate(params, measurement=FlakyMeasurement(unit, DESIRED, [3]), **PAPER_LOOP)
    assert res.success and res.converged, res.reason
    assert res.to_dict()["failed_frames"] == 1
    (event,) = [e for e in res.events if e["kind"] == "frame_failed"]
    assert event["t"] == pytest.approx(1.2) and "frame 3" in event["message"]
    assert np.isnan(res.measurements[3]).all()
    assert res.frames[3].phase == res.frames[2].phase


def test_stop_rule_halts_the_robot_during_failures():
    params = unknown_radius(60.0, 2.0, measurement="ideal-sampled", on_failure="stop",
                            duration_s=4.0)
    unit = Camera(1.0, 1.0, 0.0, 0.0)
    res = simulate(params, measurement=FlakyMeasurement(unit, DESIRED, [2, 3]))
    halted = (res.times > 0.8 + 1e-9) & (res.times <= 1.6 + 1e-9)
    at_08 = res.poses[np.searchsorted(res.times, 0.8)]
    np.testing.assert_array_equal(res.poses[halted], np.broadcast_to(at_08, (halted.sum(), 3)))
    assert np.all(res.controls[halted] == 0)
    assert not np.allclose(res.poses[-1], at_08)  # and moves again after the failures


def test_persistent_failures_stop_the_run_with_the_time():
    params = unknown_radius(60.0, 2.0, measurement="ideal-sampled", max_failed_frames=3)
    unit = Camera(1.0, 1.0, 0.0, 0.0)
    res = simulate(params, measurement=FlakyMeasurement(unit, DESIRED, range(5, 100)))
    assert not res.success and not res.converged
    assert res.stop_time_s == pytest.approx(7 * 0.4)
    assert "3 consecutive failed frames" in res.reason and "t = 2.8 s" in res.reason
    assert_finite(res)
    assert res.stop_kind is StopKind.FAILED_FRAMES


def test_objects_leaving_the_field_of_view():
    scenario = load_scenario("exp_general_motion")
    away = scenario.replace(initial=PlanarPose.from_degrees(1.0, -1.732, 20.0),
                            max_failed_frames=2, duration_s=10.0)
    res = simulate(away)
    assert not res.success and "t = 0.4 s" in res.reason
    assert "not visible" in res.reason or "behind the camera" in res.reason
    assert res.stop_kind is StopKind.NOT_VISIBLE
    cont = simulate(away, measurement="ideal")
    assert not cont.success and "left the field of view at t = 0 s" in cont.reason
    assert cont.stop_kind is StopKind.NOT_VISIBLE


def test_goal_not_reached_within_the_duration():
    res = simulate(unknown_radius(60.0, 2.0, duration_s=5.0))
    assert res.success and not res.converged
    assert "not converged within the duration (5 s)" in res.reason
    assert res.time_to_converge_s is None
    assert res.stop_kind is StopKind.COMPLETED


def test_aligned_case_stops_clearly():
    params = ServoParams(initial=PlanarPose.from_degrees(2.0, 0.0, 180.0), desired=DESIRED)
    for measurement in ("ideal", "ideal-sampled"):
        res = simulate(params, measurement=measurement, **PAPER_LOOP)
        assert not res.success and "aligned case" in res.reason
        assert res.stop_time_s == 0.0
        assert_finite(res)
        assert res.stop_kind is StopKind.ALIGNED and not res.stop_kind.ended_normally


def test_paper_signs_fail_without_a_nan_trajectory():
    res = simulate(unknown_radius(60.0, 2.0, duration_s=60.0), law="paper")
    assert not res.converged
    assert_finite(res)


def test_integrator_failure_is_reported_with_its_time():
    res = simulate(load_scenario("fig13_lambda_r_1"))  # lambda_a = 1, lambda_r = 1: singular
    assert not res.success
    assert "integrator failed at t = 0.28" in res.reason
    assert "principal point" in res.reason
    assert res.times[-1] == pytest.approx(res.stop_time_s)
    assert_finite(res)
    # the integrator failed because an epipole reached the principal point
    assert res.stop_kind is StopKind.EPIPOLE_AT_PRINCIPAL_POINT


def test_a_predicted_epipole_at_the_principal_point_ends_the_tracked_run_cleanly():
    """A start of bench_tracking's set (default scene, seed 41001, run 52) whose tracked
    goal's centre crosses the camera's optical axis in the unknown-radius phase: the
    predicted epipole (inside the integrator) goes to infinity. The run stops there with
    the reason, not with "the integrator failed"; the exact geometry agrees."""
    sc = load_scenario("exp_general_motion").replace(
        scene=load_scene("default"), measurement="ideal-sampled", tracking="predict",
        on_failure="stop", stop_on_converged=True, duration_s=10.0,
        initial=PlanarPose.from_degrees(1.41754, -0.06315, 165.38845))
    res = simulate(sc, quiet=True)
    assert res.stop_kind is StopKind.EPIPOLE_AT_PRINCIPAL_POINT
    assert "predicted epipole reached the principal point" in res.reason
    assert "integrator failed" not in res.reason
    assert res.times[-1] == pytest.approx(res.stop_time_s)
    assert_finite(res)
    # the true goal's centre is on the optical axis there too (the tracked goal is exact)
    x, z = g.baseline_in_camera(PlanarPose(*res.poses[-1]), sc.params.desired)[0]
    assert abs(x / z) < 1e-3


def test_divergence_bound():
    res = simulate(unknown_radius(60.0, 2.0, measurement="ideal-sampled", max_distance_m=1.2),
                   sign_eps=0.0, **PAPER_LOOP)
    assert not res.success and "diverged" in res.reason
    assert res.stop_kind is StopKind.DIVERGED


# ---------------------------------------------------------------- stop kinds


def test_start_at_the_goal_ends_normally():
    at_goal = ServoParams(initial=DESIRED, desired=DESIRED, duration_s=2.0)
    cont = simulate(at_goal)  # no epipoles at the goal: the continuous loop ends at once
    assert cont.stop_kind is StopKind.GOAL_AT_START and cont.stop_kind.at_goal
    assert cont.success and cont.converged and cont.stop_kind.ended_normally
    samp = simulate(at_goal, measurement="ideal-sampled", **PAPER_LOOP)  # rho = 0 at the frames
    assert samp.stop_kind is StopKind.COMPLETED and samp.success and samp.converged
    assert all(math.isnan(v) for f in samp.frames for v in f.rho_exact)  # no baseline


def test_every_frame_failing_stops_the_run_where_the_rule_says():
    params = unknown_radius(60.0, 2.0, measurement="ideal-sampled", max_failed_frames=3)
    unit = Camera(1.0, 1.0, 0.0, 0.0)
    res = simulate(params, measurement=FlakyMeasurement(unit, DESIRED, range(1000)))
    assert res.stop_kind is StopKind.FAILED_FRAMES and not res.success
    assert res.stop_time_s == pytest.approx(2 * 0.4)  # frames 0, 1, 2
    assert [f.index for f in res.frames] == [0, 1, 2]
    assert not any(f.success or f.used for f in res.frames)
    assert [f.phase for f in res.frames[:2]] == ["idle"] * 2  # no command was ever given
    np.testing.assert_array_equal(res.poses, np.broadcast_to(res.poses[0], res.poses.shape))


def test_an_epipole_measured_at_the_principal_point_stops_the_run():
    params = unknown_radius(60.0, 2.0, measurement="ideal-sampled", duration_s=2.0)
    one = simulate(params, measurement=ConstantMeasurement(math.inf, 0.1), **PAPER_LOOP)
    assert one.stop_kind is StopKind.EPIPOLE_AT_PRINCIPAL_POINT and one.stop_time_s == 0.0
    assert "an epipole is at the principal point" in one.reason
    both = simulate(params, measurement=ConstantMeasurement(math.inf, -math.inf),
                    **PAPER_LOOP)
    assert both.stop_kind is StopKind.ALIGNED and "aligned case" in both.reason
    assert len(both.frames) == 1 and not both.frames[0].used


@pytest.mark.parametrize("measurement", ["ideal", "ideal-sampled"])
def test_stop_on_converged_ends_the_run_early(measurement):
    params = unknown_radius(60.0, 1.0, measurement=measurement, duration_s=150.0,
                            stop_on_converged=True).replace(tol_position_m=1e-2,
                                                            tol_heading_deg=1.0)
    res = simulate(params)
    assert res.stop_kind is StopKind.CONVERGED and res.success and res.converged
    assert res.times[-1] < 100.0 and res.stop_time_s is None
    assert res.position_error_m <= 1e-2 and res.orientation_error_deg <= 1.0
    full = simulate(params.replace(stop_on_converged=False), duration_s=res.times[-1])
    assert full.stop_kind is StopKind.COMPLETED  # the same run to the same time


def test_a_robot_at_rest_away_from_the_goal_is_stalled():
    # m_s = 0 and m_a != 0 at every frame: the translation law commands nothing
    params = ServoParams(initial=g.circular_pose(-1.0, 2.0), desired=DESIRED, duration_s=2.0,
                         measurement="ideal-sampled")
    res = simulate(params, measurement=ConstantMeasurement(0.01, 0.01), **PAPER_LOOP)
    assert res.stop_kind is StopKind.STALLED and res.success and not res.converged
    assert "has stopped" in res.reason and np.all(res.controls == 0)


# ---------------------------------------------------------------- frame records

def epipole_rho(camera, pose, other):
    """``1/de`` of the other centre's image (the epipole) by the 3x4 camera matrix.

    Built here from the camera axes (x image-right ``(sin a, -cos a, 0)``, y down, z the
    optical axis ``(cos a, sin a, 0)``): ``e = K R_cw (C_other - C)``, ``de = e_u / e_w -
    u0``, ``rho = e_w / (e_u - u0 e_w)`` (0 at infinity).
    """
    a = pose.alpha
    R_cw = np.array([[math.sin(a), -math.cos(a), 0.0], [0.0, 0.0, -1.0],
                     [math.cos(a), math.sin(a), 0.0]])
    e = camera.K @ R_cw @ np.array([other.x - pose.x, other.y - pose.y, 0.0])
    return e[2] / (e[0] - camera.u0 * e[2])


def test_frame_records_carry_the_exact_epipoles_of_their_poses():
    lam, T = 20.0, 0.4
    params = ServoParams(initial=g.circular_pose(-1.0), desired=DESIRED, duration_s=8.0,
                         control=ControlParams(radius=1.0, lambda_=lam),
                         measurement="ideal-sampled", frame_rate_hz=1 / T)
    res = simulate(Scenario(params, PIXEL_CAMERA))
    assert len(res.frames) == 21 and all(isinstance(f, Frame) for f in res.frames)
    for k, f in enumerate(res.frames):
        assert f.index == k and f.t == pytest.approx(k * T)
        assert f.success and f.used and f.reason == "" and f.phase == "circular"
        i = int(np.argmin(np.abs(res.times - f.t)))
        np.testing.assert_allclose(f.pose.as_array(), res.poses[i], rtol=0, atol=1e-12)
        ref = (epipole_rho(PIXEL_CAMERA, f.pose, DESIRED),
               epipole_rho(PIXEL_CAMERA, DESIRED, f.pose))
        np.testing.assert_allclose(f.rho_exact, ref, rtol=1e-9)
        np.testing.assert_allclose(f.rho, ref, rtol=1e-9)  # exact measurement, no noise
    # the measurements the controller saw are the frames' ones
    np.testing.assert_array_equal(res.measurements, [f.rho for f in res.frames])


# ---------------------------------------------------------------- inputs and results

def test_malformed_scenarios_raise_scenario_errors(tmp_path):
    good = {"servo": {"initial": [0.5, -0.866, 120.0], "desired": [1.0, 0.0, 180.0]}}
    scenario_from_dict(good)
    cases = [
        ({"servo": {**good["servo"], "initial": [0.5, -0.866]}}, "initial"),
        ({"servo": {**good["servo"], "lamda_a": 1.0}}, "did you mean 'lambda_a'"),
        ({"servo": {**good["servo"], "lambda_a": -10.0}}, "lambda_a must be positive"),
        ({"servo": {**good["servo"], "radius": "big"}}, "radius"),
        ({"servo": {**good["servo"], "measurement": "camera"}}, "measurement"),
        ({"servo": {**good["servo"], "duration_s": "60"}}, "duration_s must be a number"),
        ({"servo": {**good["servo"], "measurement": "contours"}}, "needs a scene"),
        ({"servo": {"desired": [1.0, 0.0, 180.0]}}, "missing key 'initial'"),
        ({"nothing": 1}, r"missing table \[servo\]"),
    ]
    for data, match in cases:
        with pytest.raises(ScenarioError, match=match):
            scenario_from_dict(data, "case.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[servo\ninitial = 1")
    with pytest.raises(ScenarioError, match="invalid TOML"):
        load_scenario(bad)
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario(tmp_path / "missing.toml")
    with pytest.raises(ScenarioError, match="unknown parameter"):
        simulate(good["servo"], no_such_option=1)


def test_result_is_json_ready_and_integrators_are_reused():
    params = unknown_radius(60.0, 2.0, duration_s=3.0)
    simulate(params)
    before = sim._integrator.cache_info()
    res = simulate(params.replace(control=params.control.replace(r_hat0=1.5)))
    after = sim._integrator.cache_info()
    assert after.misses == before.misses and after.hits > before.hits
    d = res.to_dict(trajectory=True)
    text = json.dumps(d, allow_nan=False)
    for key in ("final_pose", "position_error_m", "orientation_error_deg", "converged",
                "time_to_converge_s", "phase_switch_s", "frames", "reason"):
        assert key in d
    assert len(json.loads(text)["trajectory"]["t"]) == len(res.times)


def test_shipped_scenarios_load_and_their_simulations_converge():
    from epiopt.scenario import shipped_scenarios

    names = shipped_scenarios()
    assert {"fig11_rhat0_0p1", "fig11_rhat0_3", "fig12_rhat0_0", "fig12_rhat0_3",
            "fig13_lambda_r_0p5", "exp_circular_known", "exp_general_motion"} <= set(names)
    for name in names:
        sc = load_scenario(name)
        assert sc.description
    for name in ("fig12_rhat0_0", "fig12_rhat0_3"):
        res = simulate(name)
        assert res.converged and res.position_error_m <= 1e-4, (name, res.reason)


# ---------------------------------------------------------------- vision in the loop

def test_vision_loop_follows_the_ideal_sampled_loop():
    scenario = load_scenario("exp_general_motion").replace(duration_s=4.0)
    vision = simulate(scenario, measurement="contours")
    ideal = simulate(scenario, measurement="ideal-sampled")
    assert vision.success and len(vision.frames) == 11
    assert all(f.success for f in vision.frames)
    np.testing.assert_allclose(vision.poses[-1, :2], ideal.poses[-1, :2], atol=2e-3)


def test_simulate_scenario_records_the_run_with_its_overrides():
    """The work item of the figure sweeps: the scenario's run and the parameters it used."""
    item = {"scenario": "fig11_rhat0_1", "overrides": {"duration_s": 1.0, "lambda_a": 0.5}}
    out = sim.simulate_scenario(item)
    ref = simulate(load_scenario("fig11_rhat0_1"), duration_s=1.0, lambda_a=0.5)
    assert out["item"] == item
    assert out["trajectory"]["x"] == pytest.approx(ref.to_dict(trajectory=True)["trajectory"]["x"])
    p = load_scenario("fig11_rhat0_1").params
    assert out["scenario"]["name"] == "fig11_rhat0_1"
    assert out["scenario"]["initial"] == pytest.approx([p.initial.x, p.initial.y,
                                                        p.initial.alpha_deg])
    assert out["scenario"]["control"]["lambda_a"] == 0.5
    assert out["scenario"]["control"]["r_hat0"] == p.control.r_hat0
    assert out["trajectory"]["t"][-1] == pytest.approx(1.0)
