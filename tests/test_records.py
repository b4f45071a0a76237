"""Typed records of a closed-loop run (epiopt.records): StopKind, Frame, ServoResult.

References: hand-built records whose JSON, errors and degrees are known by construction
(the wrapped heading error, ``hypot`` of the position error, strict JSON with NaN and
infinities as ``null``), and a short run with one failed frame for the frame log.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from factories import ConstantMeasurement, FlakyMeasurement, unknown_radius

from epiopt import Camera, PlanarPose
from epiopt.geometry import circular_pose
from epiopt.records import Frame, FrameErrors, ServoResult, StopKind
from epiopt.simulation import simulate

DESIRED = circular_pose(0.0)  # (1, 0) looking at the origin


def test_run_json_is_strict_and_keeps_the_frames():
    params = unknown_radius(60.0, 2.0, measurement="ideal-sampled", duration_s=2.0)
    unit = Camera(1.0, 1.0, 0.0, 0.0)
    res = simulate(params, measurement=FlakyMeasurement(unit, DESIRED, [3]))
    text = json.dumps(res.to_dict(trajectory=True), allow_nan=False)
    d = json.loads(text)
    assert d["stop_kind"] == "completed" and d["failed_frames"] == 1
    log = d["frame_log"]
    assert len(log) == len(res.frames) == 6
    bad = log[3]
    assert bad["rho_a"] is None and bad["rho_d"] is None  # NaN -> null
    assert not bad["success"] and not bad["used"] and "frame 3" in bad["reason"]
    for entry, f in zip(log, res.frames, strict=True):
        x, y, a = entry["pose_deg"]
        assert (x, y) == (f.pose.x, f.pose.y) and a == pytest.approx(math.degrees(f.pose.alpha))
        assert entry["rho_exact"] == pytest.approx(list(f.rho_exact))
        assert entry["t"] == f.t and entry["index"] == f.index and entry["phase"] == f.phase
    # a run stopped on an infinite measurement is strict JSON too
    inf = simulate(params, measurement=ConstantMeasurement(math.inf, 0.1))
    d = json.loads(json.dumps(inf.to_dict(trajectory=True), allow_nan=False))
    assert d["stop_kind"] == "epipole_at_principal_point"
    assert d["frame_log"][0]["rho_a"] is None and d["frame_log"][0]["rho_d"] == 0.1


# ---------------------------------------------------------------- hand-built records
def test_every_stop_kind_is_a_normal_end_or_a_stop_rule():
    normal = {StopKind.COMPLETED, StopKind.STALLED, StopKind.CONVERGED,
              StopKind.GOAL_AT_START, StopKind.GOAL_REACHED}
    assert {k for k in StopKind if k.ended_normally} == normal
    assert {k for k in StopKind if k.at_goal} == {StopKind.GOAL_AT_START,
                                                  StopKind.GOAL_REACHED}
    assert len(StopKind) == len(normal) + 9  # the nine stop rules of the docstring
    # a str enum: its value is its JSON form and compares equal to the string
    assert StopKind("not_visible") is StopKind.NOT_VISIBLE
    assert StopKind.DIVERGED == "diverged" and json.dumps(StopKind.ALIGNED) == '"aligned"'
    with pytest.raises(ValueError):
        StopKind("finished")


def test_a_frame_is_strict_json_with_its_pose_in_degrees():
    f = Frame(index=3, t=1.2, pose=PlanarPose(0.5, -0.25, math.pi / 2), rho_a=math.nan,
              rho_d=2e-3, success=False, reason="no contour", phase="circular", used=False,
              rho_exact=(math.inf, -1e-3), measure_time_s=0.01)
    assert f.rho == (f.rho_a, 2e-3)
    d = json.loads(json.dumps(f.to_dict(), allow_nan=False))
    assert d["pose_deg"] == [0.5, -0.25, pytest.approx(90.0)]
    assert d["rho_a"] is None and d["rho_d"] == 2e-3
    assert d["rho_exact"] == [None, -1e-3]
    assert (d["index"], d["t"], d["success"], d["used"]) == (3, 1.2, False, False)
    with pytest.raises(AttributeError):
        f.index = 4  # frozen


def result(poses_deg, desired_deg, **kw):
    """A ServoResult of the given ``[x, y, alpha deg]`` rows (two frames, no events)."""
    poses = np.array(poses_deg, dtype=float)
    poses[:, 2] = np.radians(poses[:, 2])
    n = len(poses)
    fields = dict(
        times=np.linspace(0.0, 1.0, n), poses=poses, phases=["translation"] * n,
        controls=np.zeros((n, 3)), states=np.zeros((n, 3)),
        measurement_times=np.array([0.0, 0.5]), measurements=np.array([[1e-3, np.nan],
                                                                      [np.inf, 0.0]]),
        frames=[], events=[], loop="continuous", success=True, converged=False,
        reason="duration reached", stop_kind=StopKind.COMPLETED, stop_time_s=None,
        time_to_converge_s=None, phase_switch_s=None, position_error_m=math.nan,
        orientation_error_deg=20.0,
        desired=np.array([desired_deg[0], desired_deg[1], math.radians(desired_deg[2])]),
        tolerances={"position_m": 1e-3})
    fields.update(kw)
    return ServoResult(**fields)


def test_servo_result_errors_wrap_the_heading_and_use_the_plane_distance():
    res = result([[4.0, 5.0, 350.0], [1.0, 1.0, 10.0], [1.3, 1.4, -170.0]], (1.0, 1.0, 10.0))
    np.testing.assert_allclose(res.position_errors, [5.0, 0.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(res.orientation_errors_deg, [20.0, 0.0, 180.0], atol=1e-9)
    np.testing.assert_array_equal(res.final_pose, res.poses[-1])


def test_servo_result_json_is_strict_and_in_degrees():
    res = result([[0.0, 0.0, 90.0], [1.0, 2.0, -45.0]], (1.0, 2.0, 180.0))
    summary = json.loads(json.dumps(res.to_dict(), allow_nan=False))
    assert summary["final_pose"] == [1.0, 2.0, pytest.approx(-45.0)]
    assert summary["desired_pose"] == [1.0, 2.0, pytest.approx(180.0)]
    assert summary["position_error_m"] is None  # NaN -> null
    assert summary["stop_kind"] == "completed" and summary["frames"] == 0
    assert summary["samples"] == 2 and summary["duration_s"] == 1.0
    assert "trajectory" not in summary
    full = json.loads(json.dumps(res.to_dict(trajectory=True), allow_nan=False))
    assert full["trajectory"]["alpha_deg"] == [pytest.approx(90.0), pytest.approx(-45.0)]
    assert full["measurements"]["rho_a"] == [1e-3, None]  # inf -> null
    assert full["measurements"]["rho_d"] == [None, 0.0]
    assert full["frame_log"] == []


# ------------------------------------------------------------
# Per-frame estimate errors (epiopt.records.FrameErrors), against angles computed here.

FU = 400.0


def direction_deg(rho):
    """Angle of the epipole direction (fu rho, 1) from image right (independent of epiopt)."""
    return math.degrees(math.atan2(1.0, FU * rho))


def frame(k, rho, exact, success=True):
    return Frame(k, 0.4 * k, PlanarPose(0.0, 0.0, 0.0), rho[0], rho[1], success, "",
                 "translation", success, exact)


def test_frame_errors_against_hand_computed_angles():
    frames = [frame(0, (2e-3, -1e-3), (2.1e-3, -0.9e-3)),
              frame(1, (0.0, 5e-4), (1e-4, 5e-4)),
              frame(2, (math.nan, math.nan), (1e-3, -1e-3), success=False)]
    fe = FrameErrors.from_frames(frames, FU)
    np.testing.assert_allclose(fe.t, [0.0, 0.4, 0.8])
    for k, f in enumerate(frames[:2]):
        for v in range(2):
            expected = direction_deg(f.rho[v]) - direction_deg(f.rho_exact[v])
            assert fe.direction_error_deg[k, v] == pytest.approx(expected, abs=1e-12)
        (ea, ed), (xa, xd) = f.rho, f.rho_exact
        assert fe.m_s_error_deg[k] == pytest.approx(math.degrees(FU * ((ea - ed) - (xa - xd))))
        assert fe.m_a_error_deg[k] == pytest.approx(math.degrees(FU * ((ea + ed) - (xa + xd))))
    assert np.isnan(fe.direction_error_deg[2]).all() and np.isnan(fe.m_s_error_deg[2])
    d = fe.to_dict()
    assert d["rho_estimated"][0] == [2e-3, -1e-3] and d["rho_exact"][1] == [1e-4, 5e-4]
    assert set(fe.to_dict(measures=False)) == {"t", "rho_exact", "rho_estimated",
                                               "direction_error_deg"}
    np.testing.assert_array_equal(d["m_a_error_deg"], fe.m_a_error_deg)


def test_no_frames_give_empty_errors():
    fe = FrameErrors.from_frames([], FU)
    assert fe.direction_error_deg.shape == (0, 2) and fe.to_dict()["t"] == []
