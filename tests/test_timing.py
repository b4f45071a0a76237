"""Per-frame timing of the vision loop (epiopt.timing), against clocks and sums done here."""

from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np
import pytest

from epiopt import PlanarPose
from epiopt.measurement import Measurement, make_measurement
from epiopt.scenario import load_scenario
from epiopt.simulation import simulate
from epiopt.timing import COSTS, TimedMeasurement, cost_statistics, frame_costs


class SleepyModel:
    """A fake measurement: each stage sleeps a known time."""

    name = "sleepy"

    def __init__(self):
        nap = {"render": 0.004, "extract": 0.006, "match": 0.001, "fit": 0.003}
        self.views = SimpleNamespace(**{k: (lambda d=d: time.sleep(d)) for k, d in nap.items()})
        self.estimator = SimpleNamespace(solve=lambda: time.sleep(0.005))
        self.nap = nap

    def measure(self, pose):
        for k in ("render", "extract", "match", "fit"):
            getattr(self.views, k)()
        self.estimator.solve()
        time.sleep(0.002)  # the rest of the measurement
        return Measurement(1e-3, -1e-3)


def test_stage_times_of_a_fake_model():
    model = TimedMeasurement(SleepyModel())
    for _ in range(3):
        assert model.measure(None).rho_a == 1e-3
    assert len(model.frames) == 3 and model.name == "sleepy"
    for f in model.frames:
        for k, d in model.model.nap.items():
            assert d <= f[k] < d + 0.05
        assert 0.005 <= f["estimate"] < 0.055
        assert f["other"] >= 0.002 and f["measure"] == pytest.approx(f["end"] - f["start"])
        assert f["other"] == pytest.approx(f["measure"] - sum(
            f[k] for k in ("render", "extract", "match", "fit", "estimate")))


def test_a_model_without_stage_functions_is_refused():
    with pytest.raises(TypeError, match="views.render"):
        TimedMeasurement(make_measurement("ideal-sampled", load_scenario("exp_general_motion")))


def test_frame_costs_from_hand_made_frames():
    stages = {"render": 0.001, "extract": 0.002, "match": 0.0, "fit": 0.003,
              "estimate": 0.004, "other": 0.0005}
    frames = [{**stages, "start": 10.0 + 0.1 * k, "end": 10.02 + 0.1 * k,
               "start_cpu": 5.0 + 0.05 * k} for k in range(4)]
    c = frame_costs(frames)
    assert set(c) == set(COSTS) and all(len(v) == 3 for v in c.values())
    np.testing.assert_allclose(c["fit"], 3.0)
    np.testing.assert_allclose(c["control"], 80.0)  # 0.1 s apart, 20 ms measuring
    np.testing.assert_allclose(c["total"], 100.0)
    np.testing.assert_allclose(c["loop"], 99.0)  # without the render (the camera)
    np.testing.assert_allclose(c["visible"], 0.0)  # not timed: none
    np.testing.assert_allclose(c["total_cpu"], 50.0)


def test_cost_statistics():
    v = [3.0, 1.0, 2.0, 10.0]
    s = cost_statistics(v)
    assert s == {"n": 4, "median": 2.5, "p95": pytest.approx(np.percentile(v, 95)),
                 "mean": 4.0, "max": 10.0}
    assert cost_statistics([])["n"] == 0 and np.isnan(cost_statistics([])["median"])


def test_timed_contour_measurement_measures_as_the_untimed_one_and_times_a_run():
    scenario = load_scenario("exp_general_motion").replace(duration_s=2.0)
    pose = PlanarPose.from_degrees(0.6, -0.7, 140.0)
    timed = TimedMeasurement.for_scenario(scenario, "contours")
    ref = make_measurement("contours", scenario).measure(pose)
    got = timed.measure(pose)
    assert got.success and (got.rho_a, got.rho_d) == pytest.approx((ref.rho_a, ref.rho_d))
    assert timed.frames[0]["fit"] > 0 and timed.frames[0]["estimate"] > 0
    # exact contours: nothing rendered, the exact contours' sampling is the camera's part
    assert timed.frames[0]["render"] > 0.0
    assert timed.setup_s > 0
    timed.frames.clear()
    res = simulate(scenario, measurement=timed)
    assert len(timed.frames) == len(res.frames)


def test_the_vision_frame_leaves_out_the_camera_stand_ins():
    """An image measurement's ``frame_time_s`` is its measurement time without the
    rendering and the simulator's visibility check, each timed here as a stage."""
    scenario = load_scenario("exp_general_motion")
    timed = TimedMeasurement.for_scenario(scenario, "image")
    for pose in (PlanarPose.from_degrees(0.6, -0.7, 140.0),
                 PlanarPose.from_degrees(0.8, -0.6, 150.0)):
        meas = timed.measure(pose)
        f = timed.frames[-1]
        assert meas.success and f["visible"] > 0.0 and f["render"] > 0.0
        camera = f["render"] + f["visible"]
        # the model's own clocks run inside the timed wrappers' (microseconds apart)
        assert meas.details["frame_time_s"] == pytest.approx(f["measure"] - camera, abs=5e-4)
        assert meas.details["frame_time_s"] < f["measure"] - 0.9 * camera
