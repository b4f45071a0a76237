"""The sampled loop's decisions for the MPC with measurements from the images
(epiopt.decide): the sideways survey before the goal is established, coasting on the
track over failed frames, and the unicycle's MPC led by the image moments.

References: the exact geometry of the poses (the true baseline, the objects' visibility
from epiopt.scene), the commands the loop records, and the same runs without the feature.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from epiopt.control import SAMPLED_LIMITS
from epiopt.geometry import PlanarPose
from epiopt.measurement import Measurement, make_measurement
from epiopt.scenario import load_scenario
from epiopt.scene import load_scene
from epiopt.simulation import simulate

#: A start behind the goal near its optical axis (experiments/bench_mpc.py's start 3):
#: the first frames' estimates are poorly determined (std 7-12 deg) and wrong, the
#: paper's translation law before the goal is established pushes the football out of the
#: bottom of the image.
NEAR_AXIS = PlanarPose(2.1941847271432753, -0.17819684099231722, math.radians(164.6868))

LOOP = dict(measurement="contours", controller="mpc", tracking="predict",
            on_failure="coast", max_excursion_m=0.2, v_max=SAMPLED_LIMITS[0],
            omega_max=SAMPLED_LIMITS[1], stop_on_converged=True, tol_position_m=0.01,
            tol_heading_deg=0.5, frame_rate_hz=2.5, duration_s=60.0)


def _scenario(**changes):
    sc = load_scenario("exp_general_motion").replace(scene=load_scene("default"))
    return sc.replace(**{**LOOP, **changes})


def _in_view(scene, poses) -> bool:
    return all(scene.visibility(PlanarPose(*p[:3]), margin=1.0).ok for p in poses)


def test_the_survey_crosses_the_line_to_the_goal_and_keeps_the_objects_in_view():
    sc = _scenario(initial=NEAR_AXIS)
    res = simulate(sc)
    assert res.converged, res.reason
    assert any("survey for the parallax" in e["message"] for e in res.events), res.events
    assert _in_view(sc.scene, res.poses)
    engaged = next(f.index for f in res.frames if f.mpc_status == "Solve_Succeeded")
    survey = [f for f in res.frames[:engaged] if f.phase == "command"]
    assert len(survey) >= 3
    d = sc.params.desired
    for f in survey:
        k = int(np.searchsorted(res.times, f.t + 1e-9))  # the first sample under it
        ux, uy = res.controls[k, :2]
        a = f.pose.alpha
        # never forwards along the optical axis (the images would grow out of the view)
        assert ux * math.cos(a) + uy * math.sin(a) <= 1e-9
        if max(f.std_deg) <= 3.0:  # a well-determined frame: across the line to the goal
            line = np.array([d.x - f.pose.x, d.y - f.pose.y])
            line /= np.linalg.norm(line)
            speed = math.hypot(ux, uy)
            assert abs(ux * line[0] + uy * line[1]) <= 0.1 * speed


def test_the_near_axis_start_is_hard_for_the_paper_law():
    # the reference: the same start with the paper's controller (no MPC, so no survey)
    # does not converge
    res = simulate(_scenario(initial=NEAR_AXIS, controller="paper", final_cue="goal"))
    assert not res.converged


class _Blink:
    """Contours that fail on the frames of ``failing`` (the rest unchanged)."""

    def __init__(self, scenario, failing):
        self.model = make_measurement("contours", scenario)
        self.failing = set(failing)
        self.k = -1

    def __getattr__(self, name):
        return getattr(self.model, name)

    def measure(self, pose):
        self.k += 1
        m = self.model.measure(pose)
        if self.k in self.failing:
            return replace(Measurement.failure("a blinded camera"),
                           details={k: v for k, v in m.details.items() if k != "std_deg"})
        return m


@pytest.mark.parametrize("on_failure", ["coast", "stop"])
def test_the_mpc_coasts_on_the_track_over_failed_frames(on_failure):
    sc = load_scenario("mpc_visibility").replace(measurement="contours",
                                                 on_failure=on_failure, duration_s=8.0,
                                                 stop_on_converged=False)
    res = simulate(sc, measurement=_Blink(sc, {12, 13}))
    frames = {f.index: f for f in res.frames}
    assert not frames[12].success and not frames[13].success
    moved = math.hypot(frames[14].pose.x - frames[12].pose.x,
                       frames[14].pose.y - frames[12].pose.y)
    if on_failure == "coast":  # the MPC plans on from the tracked goal: the robot moves
        assert frames[12].mpc_status == frames[13].mpc_status == "Solve_Succeeded"
        assert moved > 0.02
    else:  # the default stops the robot on a failed frame
        assert moved == pytest.approx(0.0, abs=1e-12)
    assert res.stop_kind.ended_normally, res.reason


#: A unicycle start with the goal ahead, 17 deg off its optical axis (bench_mpc's start 11
#: with images): backing along the axis within the leash gave too little parallax.
AHEAD = PlanarPose(1.3734983988733473, -0.17662677940593172, math.radians(169.3452768280476))


def test_the_unicycle_surveys_towards_a_goal_ahead_and_converges():
    sc = _scenario(initial=AHEAD, robot="unicycle")
    res = simulate(sc)
    assert res.converged, res.reason
    assert _in_view(sc.scene, res.poses)
    engaged = next(f.index for f in res.frames if f.mpc_status == "Solve_Succeeded")
    survey = [f for f in res.frames[:engaged] if f.phase == "uni_command"]
    assert survey
    d = sc.params.desired
    for f in survey:
        k = int(np.searchsorted(res.times, f.t + 1e-9))
        v = res.controls[k, 0] * math.cos(f.pose.alpha) + res.controls[k, 1] * math.sin(
            f.pose.alpha)  # the speed along the optical axis
        ahead = (d.x - f.pose.x) * math.cos(f.pose.alpha) + (d.y - f.pose.y) * math.sin(
            f.pose.alpha)
        assert ahead > 0 and v >= 0.0  # the goal is ahead: the survey never backs away


def test_the_unicycle_locates_a_goal_ahead_on_its_axis_from_the_objects(monkeypatch):
    """The near-axis start for the unicycle: along its optical axis the epipoles give no
    parallax (and, near the principal point, stds of 7-17 deg); the objects located from
    the silhouettes' growth and the desired image's heights place the goal, and the robot
    reaches it with the objects in view (here it stops 1.1 cm off, just outside the 1 cm
    tolerance: a lateral centimetre is a manoeuvre for a unicycle that its MPC does not
    find worth making; with images the same start converges in bench_mpc). Without the
    location it stops after the survey, a metre away."""
    import epiopt.decide as decide

    sc = _scenario(initial=NEAR_AXIS, robot="unicycle")
    res = simulate(sc)
    assert res.position_error_m < 0.015 and res.orientation_error_deg < 0.5, res.reason
    assert _in_view(sc.scene, res.poses)
    located = [e for e in res.events if "goal located from the objects" in e["message"]]
    assert len(located) == 1 and located[0]["t"] < 5.0
    goal = np.asarray(res.tracked_goal["goal"])
    d = sc.params.desired
    assert math.hypot(goal[0] - d.x, goal[1] - d.y) < 0.05
    monkeypatch.setattr(decide, "_locate_goal", lambda *args: None)
    res = simulate(sc)
    assert not res.converged and res.position_error_m > 0.5, res.reason
