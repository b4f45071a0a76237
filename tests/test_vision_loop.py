"""Vision in the loop: the image measurement (render -> extract -> fit -> estimate) at the
camera frames of the sampled loop, against the exact epipolar geometry, and the rules for
a frame whose estimate fails (epiopt.simulation, module docstring; the models are in
epiopt.measurement).

Reference values come from :func:`epiopt.geometry.inverse_displacements` at the recorded
frame poses and from the documented control law (Eq. (13) with the smoothed sign), not
from the pipeline under test.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from epiopt.geometry import circular_pose, inverse_displacements
from epiopt.measurement import ImageMeasurement, make_measurement
from epiopt.scenario import load_scenario
from epiopt.simulation import StopKind, simulate

#: Tolerances, degrees. The epipoles of these views are 600 px to infinity away from the
#: principal point and the contours 30 to 70 px across: a contour error of 0.01 px moves
#: a tangent label by about that much, and an epipole direction by about 0.1 deg
#: (d eta / d rho ~ u v ~ 2000 px^2, d angle / d rho = fu / (1 + (fu rho)^2) rad). The
#: two-object estimate during the translation stays within 0.63 deg over the whole paper
#: run (experiments/fig18_general_experiment.py); 1 deg leaves a margin.
TOL_DIRECTION_GENERAL_DEG = 1.0
#: One object, symmetric estimate (Eq. (9)) away from the mirror-symmetric start.
TOL_DIRECTION_CIRCULAR_DEG = 0.5
#: ``fu |dm_s|``: the heading error the angular law would see (rad -> deg).
TOL_MS_DEG = 1.0


def direction_deg(fu, rho):
    """Angle of an epipole direction from the optical axis (90 deg at infinity)."""
    return np.degrees(np.arctan2(1.0, fu * np.asarray(rho, dtype=float)))


def frame_arrays(scenario, result):
    """``(estimated, exact)`` ``(rho_a, rho_d)`` per frame, (K, 2) arrays."""
    est = np.array([[f.rho_a, f.rho_d] for f in result.frames], dtype=float)
    exact = np.array([inverse_displacements(scenario.camera, f.pose, scenario.params.desired)
                      for f in result.frames])
    return est, exact


def test_image_loop_estimates_follow_the_exact_geometry_general_motion():
    scenario = load_scenario("exp_general_motion").replace(duration_s=2.0)
    assert scenario.params.measurement == "image"
    res = simulate(scenario)
    assert res.success, res.reason
    assert res.measurement == "image" and len(res.frames) == 6
    assert all(f.success for f in res.frames)
    assert all(f.phase == "translation" for f in res.frames)
    est, exact = frame_arrays(scenario, res)
    # the loop's own record of the exact pair is the same
    np.testing.assert_allclose([f.rho_exact for f in res.frames], exact, rtol=1e-12)
    fu = scenario.camera.fu
    err = np.abs(direction_deg(fu, est) - direction_deg(fu, exact))
    assert err.max() <= TOL_DIRECTION_GENERAL_DEG, err
    dms = np.degrees(fu * np.abs((est[:, 0] - est[:, 1]) - (exact[:, 0] - exact[:, 1])))
    assert dms.max() <= TOL_MS_DEG, dms
    # the robot moved along its optical axis (Eq. (13)), towards the circle
    pose0, pose1 = res.poses[0], res.poses[-1]
    step = pose1[:2] - pose0[:2]
    assert abs(step[0] * math.sin(pose0[2]) - step[1] * math.cos(pose0[2])) < 1e-9
    assert np.hypot(*pose1[:2]) < np.hypot(*pose0[:2]) - 0.05


def test_image_loop_estimates_follow_the_exact_geometry_circular_motion():
    # start 40 deg before the goal on the circle (the paper's 60 deg start is the mirror
    # image of the goal in the shipped scene, where one object cannot fix the epipole)
    scenario = load_scenario("exp_circular_known").replace(
        initial=circular_pose(math.radians(-40.0)), duration_s=2.0)
    res = simulate(scenario)
    assert res.success and all(f.success for f in res.frames), res.reason
    est, exact = frame_arrays(scenario, res)
    np.testing.assert_allclose(est[:, 1], -est[:, 0], rtol=1e-12)  # symmetric: rho_d = -rho_a
    fu = scenario.camera.fu
    err = np.abs(direction_deg(fu, est) - direction_deg(fu, exact))
    assert err.max() <= TOL_DIRECTION_CIRCULAR_DEG, err
    # on the circle of Eq. (15): the camera stays 1 m from the centre, looking at it
    r = np.hypot(res.poses[:, 0], res.poses[:, 1])
    np.testing.assert_allclose(r, 1.0, atol=1e-6)
    heading_to_centre = np.arctan2(-res.poses[:, 1], -res.poses[:, 0])
    np.testing.assert_allclose(np.angle(np.exp(1j * (res.poses[:, 2] - heading_to_centre))),
                               0.0, atol=1e-6)


def corrupt_contours(model: ImageMeasurement, frames, factor=2.0):
    """Make the model's extracted actual-view contours wrong at the listed frames.

    The last contour (left to right) is magnified ``factor`` times about its centroid (a
    reflection or a merged shadow): no epipolar geometry fits it, so the estimate fails.
    """
    inner = model.views.extract
    calls = itertools.count()
    bad = set(frames)

    def extract(image, **kwargs):
        k = next(calls)
        contours = inner(image, **kwargs)
        if k in bad:
            c = contours[-1]
            centre = c.mean(axis=0)
            contours[-1] = centre + factor * (c - centre)
        return contours

    model.views.extract = extract
    return model


def translation_velocity(scenario, rho_a, rho_d):
    """Eq. (13) in epiopt's sign convention, sampled loop: ``v = lambda_t s(m_s) m_a``.

    ``s(m_s) = m_s / (|m_s| + 0.5 / fu)`` (the smoothed sign, epiopt.control), along the
    optical axis.
    """
    m_a, m_s = rho_a + rho_d, rho_a - rho_d
    fu = scenario.camera.fu
    return scenario.params.control.lambda_t * m_s / (abs(m_s) + 0.5 / fu) * m_a


@pytest.fixture(scope="module")
def general():
    return load_scenario("exp_general_motion").replace(duration_s=2.5)


def test_failed_estimate_holds_the_last_command(general):
    model = corrupt_contours(make_measurement("image", general), frames=[3])
    res = simulate(general, measurement=model)
    assert res.success, res.reason
    assert [f.success for f in res.frames] == [True] * 3 + [False] + [True] * 3
    assert [f.used for f in res.frames] == [True] * 3 + [False] + [True] * 3
    bad = res.frames[3]
    assert bad.reason.startswith("estimator failed") and bad.t == pytest.approx(1.2)
    (event,) = [e for e in res.events if e["kind"] == "frame_failed"]
    assert event["t"] == pytest.approx(1.2) and "frame 3" in event["message"]
    assert np.isnan(res.measurements[3]).all()
    assert bad.phase == "translation"
    # during (1.2, 1.6] s the robot moves with the command of frame 2 (t = 0.8 s)
    good = res.frames[2]
    v = translation_velocity(general, good.rho_a, good.rho_d)
    alpha = good.pose.alpha
    held = (res.times > 1.2 + 1e-9) & (res.times <= 1.6 + 1e-9)
    assert held.sum() >= 2
    np.testing.assert_allclose(res.controls[held, :2],
                               np.tile([v * math.cos(alpha), v * math.sin(alpha)],
                                       (held.sum(), 1)), rtol=1e-9, atol=1e-12)
    assert abs(v) > 1e-3  # a real motion is held, not a zero command
    # frame 4 is measured again and drives the robot with its own estimate
    nxt = res.frames[4]
    after = (res.times > 1.6 + 1e-9) & (res.times <= 2.0 + 1e-9)
    v4 = translation_velocity(general, nxt.rho_a, nxt.rho_d)
    np.testing.assert_allclose(np.hypot(*res.controls[after, :2].T), abs(v4), rtol=1e-9)


def test_failed_estimate_with_the_stop_rule_halts_the_robot(general):
    scenario = general.replace(on_failure="stop")
    model = corrupt_contours(make_measurement("image", scenario), frames=[3])
    res = simulate(scenario, measurement=model)
    assert res.success, res.reason
    stopped = (res.times >= 1.2 - 1e-9) & (res.times <= 1.6 + 1e-9)
    np.testing.assert_allclose(res.poses[stopped], np.tile(res.poses[stopped][0],
                                                           (stopped.sum(), 1)), atol=0)
    assert np.all(res.controls[(res.times > 1.2 + 1e-9) & (res.times <= 1.6 + 1e-9)] == 0)
    assert np.hypot(*(res.poses[-1, :2] - res.poses[stopped][-1, :2])) > 1e-3  # resumed


def test_consecutive_failed_estimates_stop_the_run(general):
    scenario = general.replace(max_failed_frames=3)
    model = corrupt_contours(make_measurement("image", scenario), frames=[2, 3, 4])
    res = simulate(scenario, measurement=model)
    assert not res.success and not res.converged
    assert res.stop_time_s == pytest.approx(1.6)
    assert "3 consecutive failed frames" in res.reason and "estimator failed" in res.reason
    assert res.stop_kind is StopKind.FAILED_FRAMES  # not a visibility failure
    assert sum(e["kind"] == "frame_failed" for e in res.events) == 3
    assert np.all(np.isfinite(res.poses))
