"""The goal tracker and the tracked sampled loop, against the exact geometry.

References: the epipoles of :func:`epiopt.geometry.inverse_displacements` (computed from
the poses without the tracker's code), the poses of the runs against the goal, and the
paper's loop (:data:`epiopt.scenario.PAPER_LOOP`) on the same starts.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from epiopt import geometry as g
from epiopt.control import SAMPLED_LIMITS, ControlParams
from epiopt.geometry import Camera, PlanarPose
from epiopt.measurement import Measurement
from epiopt.records import StopKind
from epiopt.scenario import PAPER_LOOP, Scenario, ServoParams
from epiopt.simulation import simulate
from epiopt.tracking import GoalTracker, Track, line_residual, predicted_angles

FU = 400.0
CAMERA = Camera(FU, FU, 160.0, 120.0, 320, 240)
GOAL = PlanarPose(1.0, 0.0, math.pi)
UNIT = Camera(1.0, 1.0, 0.0, 0.0)


def _rho(pose, goal=GOAL, camera=CAMERA):
    return g.inverse_displacements(camera, pose, goal)


def test_predicted_angles_are_the_epipoles_of_the_geometry():
    rng = np.random.default_rng(4)
    for _ in range(50):
        pose = PlanarPose(rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-3, 3))
        ra, rd = _rho(pose)
        ba, bd = predicted_angles([GOAL.x, GOAL.y, GOAL.alpha], [[pose.x, pose.y, pose.alpha]])
        assert math.tan(ba[0]) / FU == pytest.approx(ra, rel=1e-9, abs=1e-15)
        assert math.tan(bd[0]) / FU == pytest.approx(rd, rel=1e-9, abs=1e-15)


def test_line_residual_is_modulo_a_half_turn():
    assert line_residual(math.pi + 0.1, 0.0) == pytest.approx(0.1)
    assert line_residual(-0.5 * math.pi + 0.01, 0.5 * math.pi) == pytest.approx(0.01)


@pytest.mark.parametrize("start_deg", [-60.0, -25.0, 40.0])
def test_tracker_triangulates_the_goal_from_the_motion(start_deg):
    tracker = GoalTracker(FU)
    for k in range(8):  # along the circle about the origin: parallax on the baseline
        pose = g.circular_pose(math.radians(start_deg + 3.0 * k), 1.0)
        tracker.update((pose.x, pose.y, pose.alpha), *_rho(pose))
    est = tracker.goal()
    assert est.goal[:2] == pytest.approx([GOAL.x, GOAL.y], abs=1e-5)
    # the half turn of the heading is not in the epipoles: within 90 deg of the robot's
    assert abs(math.remainder(est.goal[2] - GOAL.alpha, math.pi)) < 1e-5
    assert tracker.established and est.position_std_m < 5e-3


def test_one_frame_gives_direction_not_distance():
    tracker = GoalTracker(FU)
    pose = g.circular_pose(math.radians(-40.0), 1.0)
    est = tracker.update((pose.x, pose.y, pose.alpha), *_rho(pose))
    d_true = math.hypot(pose.x - GOAL.x, pose.y - GOAL.y)
    assert not tracker.established and est.distance_std_m > 0.5 * d_true
    # the goal lies on the measured line: its predicted epipoles are the measured ones
    assert tracker.predict((pose.x, pose.y, pose.alpha)) == pytest.approx(_rho(pose), rel=1e-6)


def test_the_gate_rejects_another_goal_and_keeps_the_true_one():
    tracker = GoalTracker(FU)
    poses = [g.circular_pose(math.radians(-50.0 + 4.0 * k), 1.0) for k in range(8)]
    for pose in poses[:-1]:
        tracker.update((pose.x, pose.y, pose.alpha), *_rho(pose), std_deg=(0.05, 0.05))
    last = poses[-1]
    p = (last.x, last.y, last.alpha)
    other = PlanarPose(0.9, 0.15, math.pi - 0.2)  # a mirror-like wrong goal
    assert tracker.gate(p, *_rho(last), std_deg=(0.05, 0.05))
    assert not tracker.gate(p, *_rho(last, other), std_deg=(0.05, 0.05))


class _TwoCandidates:
    """Exact epipoles plus those of a wrong goal, listed as an ambiguous estimate."""

    name = "two-candidates"

    def __init__(self, camera, goal, wrong, wrong_first=True):
        self.camera, self.goal, self.wrong, self.first = camera, goal, wrong, wrong_first

    def measure(self, pose):
        right = g.inverse_displacements(self.camera, pose, self.goal)
        wrong = g.inverse_displacements(self.camera, pose, self.wrong)
        cands = [[*wrong, None, None], [*right, None, None]]
        if not self.first:
            cands.reverse()
        best = cands[0]
        return Measurement(best[0], best[1], details={"candidates": cands, "ambiguous": True})


def test_track_chooses_the_candidate_the_motion_predicts():
    track = Track(FU)
    wrong = PlanarPose(0.8, 0.3, math.pi - 0.4)
    model = _TwoCandidates(CAMERA, GOAL, wrong)
    first = g.circular_pose(math.radians(-40.0), 1.0)
    track.step((first.x, first.y, first.alpha), Measurement(*_rho(first)))
    chosen = []
    for k in range(1, 10):
        pose = g.circular_pose(math.radians(-40.0 + 3.0 * k), 1.0)
        dec = track.step((pose.x, pose.y, pose.alpha), model.measure(pose))
        assert dec.use
        chosen.append(dec.rho_a == pytest.approx(_rho(pose)[0]))
    assert all(chosen[2:])  # once the distance is known, always the true candidate


def _circle_run(delta_deg, r_hat0, **kw):
    ctrl = ControlParams(lambda_r=1.0, lambda_a=0.1, r_hat0=r_hat0, skip_translation=True)
    params = ServoParams(initial=g.circular_pose(-math.radians(delta_deg), 1.0),
                         desired=g.circular_pose(0.0, 1.0), control=ctrl,
                         measurement="ideal-sampled", frame_rate_hz=2.5, duration_s=150.0,
                         output_rate_hz=5.0, tol_position_m=1e-4, tol_heading_deg=0.01,
                         max_distance_m=50.0)
    return simulate(Scenario(params, UNIT), **kw)


@pytest.mark.parametrize("delta_deg, r_hat0", [(120.0, 1.0), (-10.0, 0.1), (5.0, 3.0)])
def test_tracked_loop_converges_where_the_held_loop_does_not(delta_deg, r_hat0):
    held = _circle_run(delta_deg, r_hat0, **PAPER_LOOP)
    assert not held.converged  # the paper's loop at 2.5 frames/s (stability map)
    free = dict(PAPER_LOOP, tracking="predict")  # no limits, no leash: the law only
    res = _circle_run(delta_deg, r_hat0, **free)
    assert res.converged, res.reason
    assert res.position_error_m <= 1e-4 and res.orientation_error_deg <= 0.01
    goal = res.tracked_goal["goal"]
    assert goal[:2] == pytest.approx([1.0, 0.0], abs=1e-5)


def test_safe_defaults_bound_a_wild_measurement():
    # a constant, wrong measurement commands a fast translation: the limits hold the
    # speed and the leash stops the robot 0.2 m beyond its start distance
    ctrl = ControlParams(lambda_t=30.0)
    params = ServoParams(initial=PlanarPose(0.0, -0.5, math.radians(100.0)),
                         desired=PlanarPose(0.0, 0.0, math.radians(90.0)), control=ctrl,
                         measurement="ideal-sampled", duration_s=20.0)

    class Wild:
        name = "wild"

        def measure(self, pose):
            return Measurement(0.2, -0.01)

    res = simulate(Scenario(params, CAMERA), measurement=Wild(), tracking="off")
    speed = np.hypot(res.controls[:, 0], res.controls[:, 1])
    assert speed.max() <= SAMPLED_LIMITS[0] * (1 + 1e-9)
    assert np.abs(res.controls[:, 2]).max() <= SAMPLED_LIMITS[1] * (1 + 1e-9)
    assert res.stop_kind is StopKind.DIVERGED and "max_excursion_m" in res.reason
    assert res.position_errors.max() <= 0.5 + 0.2 + SAMPLED_LIMITS[0] * 0.4 / 4
    wild = simulate(Scenario(params, CAMERA), measurement=Wild(), **PAPER_LOOP)
    assert np.hypot(wild.controls[:, 0], wild.controls[:, 1]).max() > 1.0  # what it was


def test_a_failed_frame_stops_the_robot_by_default():
    class FailSecond:
        name = "fail-second"

        def __init__(self):
            self.k = 0

        def measure(self, pose):
            self.k += 1
            if self.k == 3:
                return Measurement.failure("no object found")
            return Measurement(*g.inverse_displacements(UNIT, pose, g.circular_pose(0.0)))

    params = ServoParams(initial=g.circular_pose(math.radians(-30.0)),
                         desired=g.circular_pose(0.0), duration_s=2.0,
                         control=ControlParams(radius=1.0, lambda_=0.5),
                         measurement="ideal-sampled")
    res = simulate(Scenario(params, UNIT), measurement=FailSecond())
    bad = res.frames[2]
    assert not bad.used and bad.phase == "idle"
    after = (res.times > bad.t) & (res.times <= bad.t + 0.4 + 1e-9)
    assert np.all(res.controls[after] == 0.0)


class _StuckCandidate(_TwoCandidates):
    """Exact epipoles plus a wrong candidate that stays where it was on the first frame
    (a wrong minimum of the estimator, not the epipoles of any fixed goal)."""

    def measure(self, pose):
        right = g.inverse_displacements(self.camera, pose, self.goal)
        if self.wrong is None:
            self.wrong = g.inverse_displacements(self.camera, pose, PlanarPose(0.9, 0.3, 2.8))
        cands = [[*self.wrong, None, None], [*right, None, None]]
        return Measurement(*cands[0][:2], details={"candidates": cands, "ambiguous": True})


def test_a_static_wrong_goal_cannot_be_probed_away():
    # a wrong candidate that is the epipoles of another fixed goal (the mirror solution
    # of a mirror-symmetric scene is one) explains every motion: the run must say so
    model = _TwoCandidates(UNIT, g.circular_pose(0.0), PlanarPose(0.85, 0.35, math.pi - 0.5))
    params = ServoParams(initial=g.circular_pose(math.radians(-30.0)),
                         desired=g.circular_pose(0.0), duration_s=20.0,
                         control=ControlParams(radius=1.0), measurement="ideal-sampled")
    res = simulate(Scenario(params, UNIT), measurement=model)
    assert res.stop_kind is StopKind.AMBIGUOUS and "probing" in res.reason


def test_an_ambiguous_first_frame_is_resolved_by_probing():
    model = _StuckCandidate(UNIT, g.circular_pose(0.0), None)
    params = ServoParams(initial=g.circular_pose(math.radians(-30.0)),
                         desired=g.circular_pose(0.0), duration_s=120.0,
                         control=ControlParams(lambda_r=1.0, lambda_a=0.1, r_hat0=1.0,
                                               skip_translation=True),
                         measurement="ideal-sampled", tol_position_m=1e-3,
                         tol_heading_deg=0.1, stop_on_converged=True)
    res = simulate(Scenario(params, UNIT), measurement=model)
    kinds = [e["kind"] for e in res.events]
    assert "track_ambiguous" in kinds and "track_resolved" in kinds
    assert res.frames[0].phase == "probe" and res.frames[0].track == "ambiguous"
    assert res.converged, res.reason


def test_probing_that_cannot_decide_stops_with_a_reason():
    class Always:  # two candidates that stay equally consistent: the same pair twice
        name = "always"

        def measure(self, pose):
            ra, rd = g.inverse_displacements(UNIT, pose, g.circular_pose(0.0))
            return Measurement(ra, rd, details={"candidates": [[ra, rd, None, None],
                                                               [ra, rd, None, None]]})

    params = ServoParams(initial=g.circular_pose(math.radians(-30.0)),
                         desired=g.circular_pose(0.0), duration_s=20.0,
                         control=ControlParams(radius=1.0), measurement="ideal-sampled")
    res = simulate(Scenario(params, UNIT), measurement=Always())
    assert res.stop_kind is StopKind.AMBIGUOUS and not res.success
    travelled = math.hypot(*(res.poses[-1, :2] - res.poses[0, :2]))
    assert travelled <= params.probe_distance_m + 1e-9


def _assert_jacobian(tracker):
    """The fit's Jacobian against central differences of its residuals."""
    x = np.array([0.9, 0.1, 3.0])
    J = tracker._jacobian(x)
    num = np.zeros_like(J)
    for i in range(3):
        e = np.zeros(3)
        e[i] = 1e-7
        num[:, i] = (tracker._residuals(x + e) - tracker._residuals(x - e)) / 2e-7
    np.testing.assert_allclose(J, num, rtol=1e-5, atol=1e-5 * np.abs(J).max())


def test_the_fit_jacobian_matches_finite_differences():
    tracker = GoalTracker(FU)
    for k in range(5):
        pose = g.circular_pose(math.radians(-40.0 + 4.0 * k), 1.0)
        tracker.update((pose.x, pose.y, pose.alpha), *_rho(pose), std_deg=(0.1, 0.2))
    _assert_jacobian(tracker)


@pytest.mark.parametrize("key, value", [("v_max", 0.0), ("v_max", -1.0), ("omega_max", 0.0),
                                        ("max_excursion_m", -0.1), ("probe_distance_m", -1.0),
                                        ("tracking", "kalman"), ("on_failure", "pray")])
def test_bad_safety_settings_are_refused_by_name(key, value):
    from epiopt.errors import ScenarioError
    from epiopt.scenario import scenario_from_dict

    servo = {"initial": [0.5, -0.866, 120.0], "desired": [1.0, 0.0, 180.0],
             "measurement": "ideal-sampled", key: value}
    with pytest.raises(ScenarioError, match=key):
        scenario_from_dict({"servo": servo})


def test_a_start_at_the_goal_ends_at_once_with_tracking():
    params = ServoParams(initial=g.circular_pose(0.0), desired=g.circular_pose(0.0),
                         measurement="ideal-sampled", duration_s=5.0)
    res = simulate(Scenario(params, UNIT))
    assert res.stop_kind is StopKind.GOAL_AT_START and res.converged
    assert np.all(res.controls == 0.0)


def test_the_symmetric_estimator_needs_the_paper_loop():
    from epiopt.errors import ScenarioError
    from epiopt.scenario import load_scenario

    sc = load_scenario("exp_circular_known")
    assert sc.params.tracking == "off"
    with pytest.raises(ScenarioError, match="symmetric"):
        sc.replace(tracking="predict")


def _front_d(pose, goal=GOAL) -> int:
    """+1 when the robot's centre is in front of the goal camera (its depth there > 0)."""
    z = (pose.x - goal.x) * math.cos(goal.alpha) + (pose.y - goal.y) * math.sin(goal.alpha)
    return 1 if z > 0 else -1


def test_oriented_frames_fix_the_half_turn_of_the_goal_heading():
    # a robot facing away from the goal's heading (the 90 deg rule picks the wrong half
    # turn): frames that carry the orientation of the desired view give the true one
    poses = [PlanarPose(0.4 + 0.05 * k, -0.6 + 0.02 * k, math.radians(20.0 + 3 * k))
             for k in range(8)]
    for oriented in (False, True):
        tr = GoalTracker(FU)
        for p in poses:
            tr.update((p.x, p.y, p.alpha), *_rho(p), front_d=_front_d(p) if oriented else 0)
        x, y, a = tr.goal().goal
        assert (x, y) == pytest.approx((GOAL.x, GOAL.y), abs=1e-6)
        off = abs(math.degrees(math.remainder(a - GOAL.alpha, 2 * math.pi)))
        assert off == pytest.approx(0.0 if oriented else 180.0, abs=1e-4), oriented
    # votes that disagree (a wrong orientation now and then) leave the 90 deg rule
    tr = GoalTracker(FU)
    for k, p in enumerate(poses):
        tr.update((p.x, p.y, p.alpha), *_rho(p), front_d=_front_d(p) * (-1) ** k)
    off = abs(math.degrees(math.remainder(tr.goal().goal[2] - GOAL.alpha, 2 * math.pi)))
    assert off == pytest.approx(180.0, abs=1e-4)


def _with_std(pose, std_deg):
    ra, rd = _rho(pose)
    return Measurement(ra, rd, True, "", 0.0, {"std_deg": [std_deg, std_deg]})


def test_poorly_determined_frames_do_not_start_the_track_until_it_is_established():
    track = Track(FU, max_std_deg=3.0)
    poses = [g.circular_pose(math.radians(-40.0 + 3.0 * k), 1.0) for k in range(10)]
    first = track.step((poses[0].x, poses[0].y, poses[0].alpha), _with_std(poses[0], 8.0))
    assert first.status == "uncertain" and not first.use and track.tracker is None
    assert "8 deg is above 3 deg" in first.message
    for k, pose in enumerate(poses[1:], 1):
        dec = track.step((pose.x, pose.y, pose.alpha), _with_std(pose, 0.2))
        assert dec.use, (k, dec)
    assert track.tracker.established and track.was_established
    # once established, a poorly determined frame goes to the gate with its std (used)
    pose = g.circular_pose(math.radians(-7.0), 1.0)
    assert track.step((pose.x, pose.y, pose.alpha), _with_std(pose, 8.0)).status == "tracked"
    # the default keeps every frame (the paper's loops)
    assert Track(FU).step((poses[0].x, poses[0].y, poses[0].alpha),
                          _with_std(poses[0], 8.0)).status == "initialised"


def test_a_goal_located_from_the_objects_fixes_the_distance_one_frame_cannot():
    """One frame's epipoles give the line to the goal, not the distance
    (test_one_frame_gives_direction_not_distance); the goal located from the objects gives
    it: the fit combines both (the epipoles, exact, pull the located goal's error out along
    the line they allow), the half turn is the located one, and the Jacobian stays right."""
    pose = g.circular_pose(math.radians(-40.0), 1.0)
    p = (pose.x, pose.y, pose.alpha)
    located = np.array([GOAL.x + 0.03, GOAL.y - 0.02, GOAL.alpha + 0.01])
    cov = np.diag([0.02, 0.04, 0.02]) ** 2
    tracker = GoalTracker(FU)
    est = tracker.locate(p, located, cov)  # alone it starts the track
    assert tracker.located and tracker.established
    # (the weak log-distance prior of TrackerOptions pulls it by about a millimetre)
    assert est.goal[:2] == pytest.approx(located[:2], abs=2e-3)
    assert abs(math.remainder(est.goal[2] - located[2], 2 * math.pi)) < 1e-3
    est = tracker.update(p, *_rho(pose))
    assert tracker.established and est.distance_std_m < 0.05
    assert np.hypot(*(est.goal[:2] - [GOAL.x, GOAL.y])) < 0.036
    assert abs(math.remainder(est.goal[2] - GOAL.alpha, 2 * math.pi)) < 0.02
    # the robot's line to the goal holds exactly (the epipoles' std floor is 0.01 deg)
    assert tracker.predict(p)[0] == pytest.approx(_rho(pose)[0], rel=1e-3)
    # the located heading decides the half turn (not the robot's +-90 deg)
    flipped = GoalTracker(FU)
    flipped.locate(p, located + [0, 0, math.pi], cov)
    assert abs(math.remainder(flipped.goal().goal[2] - located[2] - math.pi, 2 * math.pi)) \
        < 1e-9
    _assert_jacobian(tracker)


def test_a_located_track_carries_poorly_determined_frames_on_its_prediction():
    track = Track(FU, max_std_deg=3.0)
    pose = g.circular_pose(math.radians(-40.0), 1.0)
    p = (pose.x, pose.y, pose.alpha)
    track.locate(p, np.array([GOAL.x, GOAL.y, GOAL.alpha]), np.diag([0.01, 0.01, 0.01]) ** 2)
    dec = track.step(p, _with_std(pose, 8.0))
    assert dec.status == "uncertain" and dec.use and "prediction" in dec.message
    assert (dec.rho_a, dec.rho_d) == pytest.approx(_rho(pose), rel=1e-6)
    assert track.tracker.goal().frames == 0  # not fitted
    with pytest.raises(Exception, match="positive definite"):
        GoalTracker(FU).locate(p, np.zeros(3), np.zeros((3, 3)))
