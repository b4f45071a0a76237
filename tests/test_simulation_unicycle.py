"""The unicycle in the closed loops (robot = "unicycle", epiopt.unicycle's three steps).

References: the goal pose itself (convergence to 1 cm and 0.5 deg), the step-1 closed
form ``exp(-k_rotate t)`` on the geometry of the recorded poses, the velocity limits.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from epiopt import geometry as geo
from epiopt.errors import ScenarioError
from epiopt.geometry import PlanarPose
from epiopt.measurement import IdealSampledMeasurement
from epiopt.records import StopKind
from epiopt.scenario import load_scenario, scenario_from_dict
from epiopt.simulation import simulate
from epiopt.unicycle import UNICYCLE_PHASES, bearings, claimed_start, rotation_error

CAMERA = {"fu": 400.0, "fv": 400.0, "u0": 160.0, "v0": 120.0, "width": 320, "height": 240}
DESIRED = [1.0, 0.0, 180.0]


def no_scene(initial, **servo):
    """A unicycle scenario without objects (no view limit), the default camera."""
    return scenario_from_dict({"camera": CAMERA, "servo": {
        "robot": "unicycle", "initial": list(initial), "desired": DESIRED,
        "duration_s": 120.0, "tol_position_m": 0.01, "tol_heading_deg": 0.5, **servo}})


def seeded_starts(n: int, seed: int = 15) -> list[tuple[float, float, float]]:
    """Starts 0.5-1.5 m from the goal, any heading, inside the claimed set (10 deg margin)."""
    rng = np.random.default_rng(seed)
    goal = PlanarPose.from_degrees(*DESIRED)
    out = []
    while len(out) < n:
        r, t, a = rng.uniform(0.5, 1.5), rng.uniform(-180, 180), rng.uniform(-180, 180)
        start = (1.0 + r * math.cos(math.radians(t)), r * math.sin(math.radians(t)), a)
        if claimed_start(PlanarPose.from_degrees(*start), goal, min_angle_deg=10.0):
            out.append(start)
    return out


@pytest.mark.parametrize("start", seeded_starts(6))
def test_the_scheme_converges_from_seeded_claimed_starts(start):
    res = simulate(no_scene(start))
    assert res.converged, res.reason
    assert res.position_error_m <= 0.01 and res.orientation_error_deg <= 0.5
    # the steps ran in order, each once
    order = [p for i, p in enumerate(res.phases) if i == 0 or p != res.phases[i - 1]]
    assert order == [p for p in UNICYCLE_PHASES if p in order]
    assert order[-1] == "uni_translate"


def test_step_1_in_the_loop_decays_at_its_gain():
    k = 0.7
    res = simulate(no_scene((2.0, -0.4, 90.0), unicycle={"k_rotate": k}, output_rate_hz=20.0))
    goal = PlanarPose.from_degrees(*DESIRED)
    rows = [(t, pose) for t, pose, ph in zip(res.times, res.poses, res.phases)
            if ph == "uni_rotate"]
    assert len(rows) > 20
    errs = []
    for t, (x, y, a) in rows:
        pairs = geo.baseline_in_camera(PlanarPose(x, y, a), goal)
        errs.append((t, rotation_error(*bearings(*pairs[0], *pairs[1]))))
    t0, e0 = errs[0]
    for t, e in errs[::5]:
        assert e == pytest.approx(e0 * math.exp(-k * (t - t0)), rel=1e-5, abs=1e-9)
    # the rotation is on the spot
    assert np.ptp([p[0] for _, p in rows]) < 1e-12 and np.ptp([p[1] for _, p in rows]) < 1e-12


def test_the_shipped_scenario_converges_with_both_objects_in_view():
    res = simulate("unicycle_epipoles")
    assert res.converged and res.stop_kind is StopKind.COMPLETED, res.reason
    assert res.position_error_m <= 0.01 and res.orientation_error_deg <= 0.5
    scene = load_scenario("unicycle_epipoles").scene
    for x, y, a in res.poses[::10]:
        assert scene.visibility(PlanarPose(x, y, a)).ok


@pytest.mark.parametrize("tracking", ["predict", "gate"])
def test_the_sampled_loop_with_exact_epipoles_converges_within_the_limits(tracking):
    res = simulate("unicycle_epipoles", measurement="ideal-sampled", tracking=tracking)
    assert res.converged, res.reason
    assert res.loop == "sampled" and res.position_error_m <= 0.01
    speed = np.hypot(res.controls[:, 0], res.controls[:, 1])
    assert speed.max() <= 0.25 + 1e-9 and np.abs(res.controls[:, 2]).max() <= 0.5 + 1e-9
    # no sideways motion: the velocity is along the heading
    sideways = (res.controls[:, 0] * np.sin(res.poses[:, 2])
                - res.controls[:, 1] * np.cos(res.poses[:, 2]))
    assert np.abs(sideways).max() < 1e-9


def test_a_custom_measurement_model_drives_the_unicycle():
    scenario = load_scenario("unicycle_epipoles")
    model = IdealSampledMeasurement(scenario.camera, scenario.params.desired,
                                    scene=scenario.scene)
    res = simulate(scenario, measurement=model)
    assert res.converged, res.reason


def test_the_visibility_rule_still_stops_the_unicycle():
    res = simulate("unicycle_epipoles", initial=PlanarPose.from_degrees(2.0, 0.3, 175.0))
    assert res.stop_kind is StopKind.NOT_VISIBLE and not res.converged


def test_the_holonomic_robot_is_unchanged_by_default():
    scenario = load_scenario("fig11_rhat0_1")
    assert scenario.params.robot == "holonomic"
    res = simulate(scenario, duration_s=5.0)
    assert not any(p in UNICYCLE_PHASES for p in res.phases)


# ---------------------------------------------------------------- refused

@pytest.mark.parametrize("servo, words", [
    ({"robot": "tricycle"}, "robot"),
    ({"robot": "unicycle", "measurement": "ideal-sampled", "tracking": "off"},
     "tracking"),
    ({"robot": "unicycle", "radius": 1.0}, "radius"),
    ({"robot": "unicycle", "unicycle": {"k_turn": 1.0}}, "k_turn"),
])
def test_combinations_that_cannot_work_are_refused(servo, words):
    with pytest.raises(ScenarioError, match=words):
        scenario_from_dict({"servo": {"initial": [2.0, 0.0, 170.0], "desired": DESIRED,
                                      **servo}})


def test_a_custom_model_without_tracking_is_refused():
    scenario = load_scenario("unicycle_epipoles").replace(tracking="off")
    model = IdealSampledMeasurement(scenario.camera, scenario.params.desired)
    with pytest.raises(ScenarioError, match="tracking"):
        simulate(scenario, measurement=model)


def test_a_start_beside_the_desired_camera_needs_the_symmetric_term():
    # 0.41 m from the goal, phi_d = -94.5 deg: with d_hat = 1 m the plain linearisation
    # lets phi_a cross -90 deg and the robot drives away with the opposite heading
    start = (1.031872870449126, -0.40515529636578185, -28.372026877576104)
    plain = simulate(no_scene(start, unicycle={"k_symmetric": 0.0}))
    assert not plain.converged and plain.position_error_m > 1.0
    res = simulate(no_scene(start))
    assert res.converged, res.reason


# ---------------------------------------------------------------- near the goal's axis

#: The sampled loop of ``experiments/bench_mpc.py``: exact epipoles at 2.5 frames/s, the
#: tracked goal predicted between frames, the loop's velocity limits.
BENCH_LOOP = {"measurement": "ideal-sampled", "tracking": "predict", "on_failure": "stop",
              "v_max": 0.25, "omega_max": 0.5, "stop_on_converged": True,
              "frame_rate_hz": 2.5, "duration_s": 60.0}


@pytest.mark.parametrize("start", [
    (1.7386999964004015, 0.015254096367751432, -179.24971918799812),  # bench_mpc run 27
    (1.4871830951581786, -0.002405907501444385, 176.87814123360923),  # bench_mpc run 64
])
def test_the_sampled_loop_converges_from_behind_the_goal_near_its_axis(start):
    # step 3 used to drop the tracked goal once its "established" criterion (distance
    # known to a quarter of itself) failed again 1-4 cm from the goal: 5 failed frames
    res = simulate(no_scene(start, **BENCH_LOOP))
    assert claimed_start(PlanarPose.from_degrees(*start), PlanarPose.from_degrees(*DESIRED))
    assert res.converged, res.reason
    assert res.position_error_m <= 0.01 and res.orientation_error_deg <= 0.5


def test_a_frame_the_unicycle_cannot_use_names_the_cause():
    # on the goal's optical axis, heading the goal's way: the epipoles are at the principal
    # point, step 3 starts at once and needs the goal's depth, which the tracked goal does
    # not have yet (no parallax): every failed frame says so
    res = simulate(no_scene((1.5, 0.0, 180.0), **BENCH_LOOP))
    assert res.stop_kind is StopKind.FAILED_FRAMES
    failed = [e["message"] for e in res.events if e["kind"] == "frame_failed"]
    assert len(failed) == 5
    for message in failed + [res.reason]:
        assert "step 3 needs the tracked goal" in message, message
