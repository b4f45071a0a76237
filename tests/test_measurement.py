"""Measurement models of the sampled loop (epiopt.measurement) against the exact geometry.

Independent references: :func:`epiopt.geometry.inverse_displacements` at the measured
pose (the exact epipoles), the scene's own visibility check, and the shift of the
epipole by a known principal-point error.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from epiopt import Camera, PlanarPose, SceneError
from epiopt import geometry as g
from epiopt.measurement import (
    ContourMeasurement,
    IdealSampledMeasurement,
    ImageMeasurement,
    Measurement,
    MeasurementModel,
    make_measurement,
)
from epiopt.scenario import ServoParams, load_scenario
from epiopt.simulation import StopKind, simulate

DESIRED = g.circular_pose(0.0)  # (1, 0) looking at the origin
FACING_AWAY = PlanarPose.from_degrees(1.0, -1.732, 20.0)  # the objects behind the camera


def epipole_angles(camera, rho_a, rho_d):
    """Directions of the epipoles from the optical axis, degrees (defined at infinity)."""
    return [math.degrees(math.atan2(1.0, camera.fu * r)) for r in (rho_a, rho_d)]


def test_ideal_sampled_measurement_models():
    camera = Camera(400.0, 400.0, 160.0, 120.0)
    actual = PlanarPose.from_degrees(0.5, -0.866, 120.0)
    m = IdealSampledMeasurement(camera, DESIRED).measure(actual)
    assert (m.rho_a, m.rho_d) == pytest.approx(g.inverse_displacements(camera, actual, DESIRED))
    biased = IdealSampledMeasurement(camera, DESIRED, principal_point_error_px=4.0).measure(actual)
    assert 1 / biased.rho_a == pytest.approx(1 / m.rho_a - 4.0)  # de measured from u0 + 4
    at_goal = IdealSampledMeasurement(camera, DESIRED).measure(DESIRED)
    assert at_goal.success and (at_goal.rho_a, at_goal.rho_d) == (0.0, 0.0)
    assert at_goal.details["coincident_centres"]
    res = simulate(ServoParams(initial=DESIRED, desired=DESIRED, duration_s=2.0,
                               measurement="ideal-sampled"))
    assert res.success and res.converged and np.all(res.controls == 0)
    res = simulate(ServoParams(initial=DESIRED, desired=DESIRED, duration_s=2.0))
    assert res.success and res.converged and "the initial pose is the goal" in res.reason


def test_make_measurement_builds_the_named_models():
    scenario = load_scenario("exp_general_motion")
    for name, cls in (("ideal", IdealSampledMeasurement),
                      ("ideal-sampled", IdealSampledMeasurement),
                      ("contours", ContourMeasurement), ("image", ImageMeasurement)):
        model = make_measurement(name, scenario)
        assert type(model) is cls and isinstance(model, MeasurementModel)


def test_visibility_failures_are_flagged_and_others_are_not():
    scenario = load_scenario("exp_general_motion")
    ideal = make_measurement("ideal-sampled", scenario)
    contours = make_measurement("contours", scenario)
    for model in (ideal, contours):
        m = model.measure(FACING_AWAY)
        assert not m.success and m.not_visible and math.isnan(m.rho_a)
        # the scene's own check says the same
        with pytest.raises(SceneError, match="behind the camera"):
            scenario.scene.check_visible(FACING_AWAY)
        assert "behind the camera" in m.reason
    assert ideal.measure(scenario.params.initial).success
    plain = Measurement.failure("estimator failed: no start converged")
    assert not plain.not_visible and plain.to_dict()["not_visible"] is False
    assert Measurement.failure("x", not_visible=True, k=1).details == {"k": 1}


def test_contour_measurement_agrees_with_the_exact_epipoles():
    scenario = load_scenario("exp_general_motion")
    vision = make_measurement("contours", scenario)
    ideal = make_measurement("ideal-sampled", scenario)
    for pose in (scenario.params.initial, PlanarPose.from_degrees(0.6, -0.7, 140.0),
                 PlanarPose.from_degrees(0.95, -0.1, 175.0)):
        m, ref = vision.measure(pose), ideal.measure(pose)
        assert m.success, m.reason
        np.testing.assert_allclose(epipole_angles(scenario.camera, m.rho_a, m.rho_d),
                                   epipole_angles(scenario.camera, ref.rho_a, ref.rho_d),
                                   atol=0.2)


def test_image_measurement_agrees_with_the_exact_epipoles():
    scenario = load_scenario("exp_general_motion")
    vision = make_measurement("image", scenario)
    ideal = make_measurement("ideal-sampled", scenario)
    for pose in (scenario.params.initial, PlanarPose.from_degrees(0.6, -0.7, 140.0)):
        m, ref = vision.measure(pose), ideal.measure(pose)
        assert m.success, m.reason
        np.testing.assert_allclose(epipole_angles(scenario.camera, m.rho_a, m.rho_d),
                                   epipole_angles(scenario.camera, ref.rho_a, ref.rho_d),
                                   atol=2.0)
    away = vision.measure(FACING_AWAY)
    assert not away.success and "behind the camera" in away.reason
    assert away.not_visible


def test_frames_failing_for_visibility_stop_as_not_visible():
    scenario = load_scenario("exp_general_motion").replace(
        initial=FACING_AWAY, max_failed_frames=2, duration_s=10.0)
    res = simulate(scenario, measurement="ideal-sampled")
    assert res.stop_kind is StopKind.NOT_VISIBLE and not res.success
    assert "2 consecutive failed frames" in res.reason
    assert [f.success for f in res.frames] == [False, False]


def test_frame_time_leaves_out_the_rendering(monkeypatch):
    import time

    import epiopt.pipeline as pipeline

    real = pipeline.render

    # a camera that takes 1 s to deliver an image (longer than a frame's pipeline even on
    # a busy machine, where the first frame's solver build took 0.5 s)
    delay = 1.0

    def slow_render(*args, **kw):
        time.sleep(delay)
        return real(*args, **kw)

    monkeypatch.setattr(pipeline, "render", slow_render)
    scenario = load_scenario("exp_general_motion").replace(duration_s=0.8)
    model = make_measurement("image", scenario)
    t0 = time.perf_counter()
    res = simulate(scenario, measurement=model)
    wall = time.perf_counter() - t0
    times = [f.frame_time_s for f in res.frames]
    assert len(times) == 3 and all(0.0 < v < delay for v in times)
    assert sum(times) < wall - 3 * delay  # the three renderings are not in it
    log = res.to_dict(trajectory=True)["frame_log"]
    assert [e["frame_time_s"] for e in log] == pytest.approx(times)
    assert all(f.frame_time_s >= f.measure_time_s for f in res.frames)  # the estimate in it


def test_a_poorly_determined_estimate_is_not_warm_started_from(monkeypatch):
    from dataclasses import replace

    from epiopt.measurement import WARM_STD_DEG

    scenario = load_scenario("exp_general_motion")
    model = make_measurement("contours", scenario)
    pose = scenario.params.initial
    assert model.measure(pose).success and model.previous is not None
    seen = []
    real = model.estimator.solve

    def spy(*args, warm_start=None, **kw):
        seen.append(warm_start)
        return real(*args, warm_start=warm_start, **kw)

    monkeypatch.setattr(model.estimator, "solve", spy)
    good = model.previous
    assert max(good.std_deg) <= WARM_STD_DEG
    loose = model.previous = replace(good, std_deg=(0.5, 2.0 * WARM_STD_DEG))
    model.measure(pose)
    assert seen[-1] is loose  # by default (the paper's loops) every warm start
    model.warm_std_deg = WARM_STD_DEG  # as the MPC's loop sets it
    model.previous = good
    model.measure(pose)
    assert seen[-1] is good  # a well-determined estimate: the warm start
    model.previous = replace(good, std_deg=(0.5, 2.0 * WARM_STD_DEG))
    model.measure(pose)
    assert seen[-1] is None  # a poorly determined one: searched again (cold)
    for std in ((math.nan, 0.5), (0.5, math.nan)):
        model.previous = replace(good, std_deg=std)
        model.measure(pose)
        assert seen[-1] is None  # unknown std: cold as well
