"""Tests of epiopt.servo_study: the metrics of a comparison run and their summaries.

References: a straight path's length is the distance between its ends; a sphere on the
optical axis images as a circle about the principal point of radius
``fu r / sqrt(d^2 - r^2)`` (the half-angle of the cone tangent to the sphere), so the
distance of its image to the image border is known without quadrics.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from factories import paper_camera

from epiopt import servo_study
from epiopt.errors import ScenarioError
from epiopt.geometry import Camera, PlanarPose
from epiopt.scene import Scene, Sphere
from epiopt.servo_study import (
    border_distance_px,
    comparison_overrides,
    path_length_m,
    run_start,
    summarise_comparison,
    view_margins_px,
)


def test_a_straight_path_is_as_long_as_the_distance_between_its_ends():
    t = np.linspace(0.0, 1.0, 11) ** 2  # uneven steps along the line
    poses = np.column_stack([1.0 + 3.0 * t, -2.0 + 4.0 * t, np.full_like(t, 0.3)])
    assert path_length_m(poses) == pytest.approx(5.0, rel=1e-12)
    # there and back again: twice; a single pose: zero
    back = np.vstack([poses, poses[::-1]])
    assert path_length_m(back) == pytest.approx(10.0, rel=1e-12)
    assert path_length_m(poses[:1]) == 0.0


def test_a_circle_s_polygon_approaches_its_circumference():
    phi = np.linspace(0.0, 2 * math.pi, 2001)
    poses = np.column_stack([0.7 * np.cos(phi), 0.7 * np.sin(phi), phi])
    assert path_length_m(poses) == pytest.approx(2 * math.pi * 0.7, rel=1e-6)


def _axis_sphere(d: float, r: float, u0: float, v0: float) -> tuple[Scene, PlanarPose]:
    """A sphere at distance d on the optical axis of a camera at (0.2, -0.1) turned 30 deg."""
    cam = Camera(400.0, 400.0, u0, v0, 320, 240)
    a = math.radians(30.0)
    pose = PlanarPose(0.2, -0.1, a)
    centre = (0.2 + d * math.cos(a), -0.1 + d * math.sin(a), 0.0)
    return Scene(cam, (Sphere(centre, r),)), pose


@pytest.mark.parametrize("d, r, u0, v0", [(2.0, 0.1, 160.0, 120.0), (1.5, 0.2, 90.0, 120.0),
                                          (3.0, 0.15, 160.0, 200.0), (0.5, 0.2, 150.0, 130.0)])
def test_border_distance_of_a_sphere_on_the_axis_is_the_closed_form(d, r, u0, v0):
    scene, pose = _axis_sphere(d, r, u0, v0)
    radius = 400.0 * r / math.sqrt(d * d - r * r)  # image circle about (u0, v0), px
    expected = min(u0 + 0.5 - radius, 319.5 - u0 - radius, v0 + 0.5 - radius,
                   239.5 - v0 - radius)
    assert border_distance_px(scene, pose) == pytest.approx(expected, abs=1e-6)


def test_border_distance_agrees_with_scene_visibility_margins():
    scene, pose = _axis_sphere(1.5, 0.2, 90.0, 120.0)
    b = border_distance_px(scene, pose)
    assert b > 0
    assert scene.visibility(pose, margin=b - 1e-6).objects[0].inside
    assert not scene.visibility(pose, margin=b + 1e-6).objects[0].inside
    # partly outside: the image circle crosses the left border (negative distance)
    scene, pose = _axis_sphere(0.5, 0.2, 40.0, 120.0)
    assert border_distance_px(scene, pose) < 0
    assert not scene.visibility(pose, margin=0.0).ok


def test_border_distance_of_an_object_behind_the_camera_is_minus_infinity():
    scene = Scene(paper_camera(), (Sphere((-1.0, 0.0, 0.0), 0.1),))
    pose = PlanarPose(0.0, 0.0, 0.0)  # looking along +x, the sphere behind
    assert border_distance_px(scene, pose) == -math.inf
    poses = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, math.pi]])
    m = view_margins_px(scene, poses)
    assert m[0] == -math.inf and m[1] == pytest.approx(
        min(160.5, 159.5, 120.5, 119.5) - 400.0 * 0.1 / math.sqrt(1 - 0.01), abs=1e-6)


def test_a_pair_this_version_lacks_is_refused_and_its_defaults_left_out(monkeypatch):
    monkeypatch.setattr(servo_study, "SERVO_KEYS", {})
    assert comparison_overrides("exp_general_motion", "holonomic", "paper") == {}
    assert comparison_overrides("exp_general_motion", "holonomic", "paper",
                                measurement="image") == {"measurement": "image"}
    with pytest.raises(ScenarioError, match="measurement"):  # checked with the scenario
        comparison_overrides("exp_general_motion", "holonomic", "paper", measurement="x")
    with pytest.raises(ScenarioError, match="robot = 'unicycle' is not available"):
        comparison_overrides("exp_general_motion", "unicycle", "paper")
    with pytest.raises(ScenarioError, match="controller = 'mpc' is not available"):
        comparison_overrides("exp_general_motion", "holonomic", "mpc")


def test_a_known_key_is_passed_on_and_checked_by_the_scenario(monkeypatch):
    seen = []

    class FakeScenario:
        def replace(self, **changes):
            seen.append(changes)
            if changes.get("controller") == "bad":
                raise ScenarioError("[servo] controller: refused")
            return self

    monkeypatch.setattr(servo_study, "SERVO_KEYS", {"robot": None, "controller": None})
    assert comparison_overrides(FakeScenario(), "unicycle", "mpc", duration_s=5.0) == {
        "robot": "unicycle", "controller": "mpc", "duration_s": 5.0}
    assert seen == [{"robot": "unicycle", "controller": "mpc", "duration_s": 5.0}]
    with pytest.raises(ScenarioError, match="refused"):
        comparison_overrides(FakeScenario(), "unicycle", "bad")


def test_a_run_s_record_carries_the_comparison_metrics():
    item = {"scenario": "exp_general_motion", "scene": "default",
            "start": [1.15, -0.1, 175.0],
            "overrides": {"measurement": "ideal-sampled", "tracking": "predict",
                          "on_failure": "stop", "duration_s": 8.0}}
    rec = run_start(item)
    for old in ("converged", "stop_kind", "reason", "excursion_m", "max_speed_m_s",
                "max_omega_rad_s", "frames", "wall_time_s"):  # kept as they were
        assert old in rec
    assert rec["robot"] == "holonomic" and rec["controller"] == "paper"
    assert rec["measurement"] == "ideal-sampled"
    # the path is at least the straight line from the start to where it ended, and the
    # margin is the smallest one over the recorded poses (one of them: the start)
    from epiopt.scenario import load_scenario
    from epiopt.scene import load_scene
    from epiopt.simulation import simulate
    sc = load_scenario("exp_general_motion").replace(
        scene=load_scene("default"), initial=PlanarPose(1.15, -0.1, math.radians(175.0)),
        **item["overrides"])
    res = simulate(sc)
    assert rec["path_length_m"] == pytest.approx(path_length_m(res.poses), rel=1e-9)
    assert rec["path_length_m"] >= math.hypot(*(res.poses[-1, :2] - res.poses[0, :2]))
    start_margin = border_distance_px(sc.scene, sc.params.initial)
    assert rec["min_border_px"] <= start_margin + 1e-9
    assert rec["in_view_throughout"] is (rec["min_border_px"] >= 0)
    times = [f.frame_time_s * 1e3 for f in res.frames]
    assert min(times) <= rec["frame_time_ms_median"] <= rec["frame_time_ms_p95"] <= max(times)
    assert "trajectory" not in rec
    traj = run_start(dict(item, trajectory=True))
    assert np.allclose(traj["trajectory"]["t"], res.times)
    assert np.allclose(np.array(traj["trajectory"]["pose_deg"])[:, 2],
                       np.degrees(res.poses[:, 2]))
    assert traj["desired_deg"] == pytest.approx([1.0, 0.0, 180.0])


def _record(converged, border, path=1.0, t=10.0, kind="converged"):
    return {"converged": converged, "in_view_throughout": border >= 0, "min_border_px": border,
            "path_length_m": path, "time_to_converge_s": t if converged else None,
            "stop_kind": kind, "wall_time_s": 1.0, "frame_time_ms_median": t / 10,
            "frame_time_ms_p95": t / 5}


def test_the_comparison_summary_counts_success_only_with_the_view_kept():
    runs = [_record(True, 5.0, 1.0, 10.0), _record(True, -2.0, 2.0, 30.0),
            _record(False, -40.0, 0.5, kind="not_visible"), _record(True, 12.0, 3.0, 20.0)]
    s = summarise_comparison(runs)
    assert (s["runs"], s["converged"], s["success_in_view"], s["in_view"]) == (4, 3, 2, 2)
    assert s["fraction_success_in_view"] == 0.5 and s["fraction_converged"] == 0.75
    assert s["median_path_length_m"] == 2.0 and s["median_time_to_converge_s"] == 20.0
    assert s["min_border_px"] == -40.0 and s["median_min_border_px"] == 1.5
    assert s["stop_kinds"] == {"converged": 3, "not_visible": 1}
    assert s["frame_time_ms_median"] == 1.5 and s["frame_time_ms_p95"] == 3.0
    empty = summarise_comparison([])
    assert empty["runs"] == 0 and empty["median_path_length_m"] is None


def test_the_start_summary_records_the_ranges_the_starts_were_drawn_with():
    from epiopt.servo_study import StartRanges, summarise_starts

    runs = [dict(_record(True, 5.0), reason="", excursion_m=0.0, max_speed_m_s=0.1,
                 max_omega_rad_s=0.1)]
    wide = StartRanges(distance_m=(0.4, 1.5))
    assert summarise_starts(runs, leash_m=None, limits=(1, 1), ranges=wide)["ranges"][
        "distance_m"] == (0.4, 1.5)
    assert summarise_starts(runs, leash_m=None, limits=(1, 1))["ranges"]["distance_m"] == (
        0.4, 1.0)  # the defaults, as before
