"""The receding-horizon controller (epiopt.mpc) and its place in the sampled loop."""

from __future__ import annotations

import inspect
import math

import casadi as ca
import numpy as np
import pytest

from epiopt.errors import ScenarioError
from epiopt.geometry import PlanarPose
from epiopt.mpc import (
    MIN_GAP_PX,
    MpcController,
    MpcOptions,
    column_extents,
    fov_constants,
    fov_margins,
    image_border_px,
    object_circles,
    step_function,
)
from epiopt.robots import world_velocity
from epiopt.scenario import load_scenario
from epiopt.scene import Scene, Sphere, load_scene
from epiopt.simulation import simulate

GOAL = np.array([1.0, 0.0, math.pi])
LIMITS = (0.25, 0.5)
PERIOD = 0.4
NO_OBJECTS = np.zeros((0, 9))


def _exact_step(robot, pose, u, period):
    """The held command integrated by CVODES (tight tolerances), independent of RK4."""
    x = ca.SX.sym("x", 3)
    ode = ca.vertcat(*world_velocity(robot, x[2], [float(v) for v in u]))
    F = ca.integrator("exact", "cvodes", {"x": x, "ode": ode}, 0.0, period,
                      {"abstol": 1e-13, "reltol": 1e-12})
    return np.array(F(x0=pose)["xf"]).ravel()


def _closed_loop(ctl, start, goal, frames, robot="holonomic"):
    """The controller on exact motion (CVODES): poses at the frames and the results."""
    s, poses, results = np.array(start, dtype=float), [np.array(start, dtype=float)], []
    for _ in range(frames):
        r = ctl.solve(s, goal)
        assert r.success, r.status
        results.append(r)
        s = _exact_step(robot, s, r.command, PERIOD)
        poses.append(s)
    return np.array(poses), results


@pytest.mark.parametrize("robot, u", [("holonomic", (0.2, -0.1, 0.4)),
                                      ("unicycle", (0.25, 0.5)), ("unicycle", (-0.2, -0.45))])
def test_discretisation_is_the_exact_held_motion(robot, u):
    pose = np.array([0.3, -1.2, 2.1])
    F = step_function(robot, PERIOD, 4)
    rk4 = np.array(F(pose, u)).ravel()
    np.testing.assert_allclose(rk4, _exact_step(robot, pose, u, PERIOD), atol=1e-8, rtol=0)


def test_goal_reaching_without_objects_heads_straight_at_the_goal():
    # isotropic speed limit, position cost and effort: the optimal holonomic path is the
    # straight segment to the goal (symmetry about it), whatever the heading does
    start = np.array([0.2, -0.4, 2.0])
    ctl = MpcController("holonomic", load_scene("default").camera, PERIOD, LIMITS, NO_OBJECTS)
    poses, results = _closed_loop(ctl, start, GOAL, 40)
    d = GOAL[:2] - start[:2]
    n = np.array([-d[1], d[0]]) / np.hypot(*d)
    assert np.max(np.abs((results[0].path[:, :2] - start[:2]) @ n)) < 1e-6
    assert np.max(np.abs((poses[:, :2] - start[:2]) @ n)) < 1e-6
    assert np.hypot(*(poses[-1, :2] - GOAL[:2])) < 1e-4
    assert abs(math.remainder(poses[-1, 2] - GOAL[2], 2 * math.pi)) < math.radians(0.01)
    speeds = [math.hypot(*r.command[:2]) for r in results]
    assert max(speeds) <= LIMITS[0] * (1 + 1e-6)
    assert max(abs(r.command[2]) for r in results) <= LIMITS[1] * (1 + 1e-6)
    assert all(r.slack == 0.0 for r in results)


def test_unicycle_reaches_a_goal_behind_it():
    start = np.array([0.6, 0.0, math.pi])  # the goal 0.4 m behind along the optical axis
    ctl = MpcController("unicycle", load_scene("default").camera, PERIOD, LIMITS, NO_OBJECTS)
    poses, results = _closed_loop(ctl, start, GOAL, 15, robot="unicycle")
    assert np.hypot(*(poses[-1, :2] - GOAL[:2])) < 1e-3
    assert results[0].command[0] < 0  # backwards, no turn needed
    assert np.max(np.abs(poses[:, 1])) < 1e-9


def test_fov_constraints_are_the_image_borders():
    # the OCP's border distances vanish where the exact silhouette touches the border
    scene = Scene(load_scene("default").camera, [Sphere(center=(0.0, 0.0, -0.3), radius=0.1)])
    trig = fov_constants(scene.camera, 0.0)
    obj = object_circles(scene)
    # turn a camera 2 m away until the sphere's right margin is zero, then compare
    for sign in (1.0, -1.0):
        lo, hi = 0.0, 0.5
        for _ in range(60):
            a = 0.5 * (lo + hi)
            m = fov_margins([[2.0, 0.0, math.pi + sign * a]], obj, trig)[0, 0]
            if min(m[:2]) > 0:
                lo = a
            else:
                hi = a
        pose = PlanarPose(2.0, 0.0, math.pi + sign * lo)
        assert abs(image_border_px(scene, pose)) < 1e-3


def _visible_along(scene, poses, margin=1.0):
    return all(scene.visibility(PlanarPose(*p[:3]), margin=margin).ok for p in poses)


def test_a_binding_fov_keeps_the_objects_in_view():
    # heading straight at the goal from here loses the sphere after two frames; the
    # constrained controller keeps both objects in the image along the whole motion
    scene = load_scene("default")
    start = np.array([1.513, -1.4095, math.radians(130.0)])
    free = MpcController("holonomic", scene.camera, PERIOD, LIMITS, NO_OBJECTS)
    poses_free, _ = _closed_loop(free, start, GOAL, 6)
    assert not _visible_along(scene, poses_free)
    ctl = MpcController("holonomic", scene.camera, PERIOD, LIMITS, object_circles(scene))
    poses, results = _closed_loop(ctl, start, GOAL, 45)
    fine = [_exact_step("holonomic", p, r.command, t) for p, r in zip(poses, results)
            for t in (0.1, 0.2, 0.3)]  # between the frames too
    assert _visible_along(scene, list(poses) + fine)
    assert all(r.slack < 1e-7 for r in results)
    assert np.hypot(*(poses[-1, :2] - GOAL[:2])) < 0.01
    assert min(image_border_px(scene, PlanarPose(*p)) for p in poses) > 1.0


def test_an_infeasible_start_gives_the_least_violation_and_reports_it():
    scene = load_scene("default")
    start = np.array([1.0, 0.0, math.pi + math.radians(40.0)])  # both objects out of view
    ctl = MpcController("holonomic", scene.camera, PERIOD, LIMITS, object_circles(scene))
    r = ctl.solve(start, GOAL)
    assert r.success and r.slack > 0.01
    assert r.command[2] < 0  # turning back towards the objects


def _issue_start():
    """1.5 m from the goal, turned 50 deg (epiopt/data/scenarios/mpc_visibility.toml)."""
    return load_scenario("mpc_visibility")


def test_mpc_scenario_converges_with_every_object_in_view():
    sc = _issue_start()
    res = simulate(sc, stop_on_converged=False, duration_s=25.0)
    assert res.converged, res.reason
    assert res.loop == "sampled"
    assert _visible_along(sc.scene, res.poses)
    solved = [f for f in res.frames if f.mpc_status == "Solve_Succeeded"]
    assert len(solved) >= len(res.frames) - 2  # the laws act until the goal is established
    assert all(f.mpc_slack < 1e-6 for f in solved)
    assert min(f.border_px for f in res.frames) > 1.0
    log = res.to_dict(trajectory=True)["frame_log"]
    assert log[-1]["mpc_status"] == "Solve_Succeeded" and log[-1]["border_px"] > 1.0


def test_the_paper_law_loses_the_view_from_the_issue_start():
    sc = _issue_start()
    res = simulate(sc, controller="paper")  # the continuous loop, exact epipoles
    assert res.stop_kind.value == "not_visible", res.reason
    assert res.phase_switch_s < res.stop_time_s < 45.0
    free = simulate(sc, controller="paper", check_visibility=False, duration_s=300.0)
    assert free.converged, free.reason


@pytest.mark.parametrize("robot, u", [("holonomic", (0.2, -0.1, 0.4)),
                                      ("unicycle", (-0.2, 0.45))])
def test_the_loop_holds_the_command_as_the_ocp_predicts(robot, u):
    from epiopt.loop import _P, COMMAND_PHASES, _Run
    from epiopt.simulation import IntegratorOptions

    run = _Run(_issue_start(), IntegratorOptions(), True)
    pv = run.pvec.copy()
    for name, value in zip(("u1", "u2", "u3"), u):
        pv[_P[name]] = value
    s0 = np.array([0.3, -1.2, 2.1, 0.0, 0.0, 0.0])
    out = run.integrate(COMMAND_PHASES[robot], False, s0, pv, PERIOD, 1, 0.0)[:3, 0]
    F = step_function(robot, PERIOD, 4)
    np.testing.assert_allclose(out, np.array(F(s0[:3], u)).ravel(), atol=1e-8, rtol=0)


@pytest.mark.parametrize("bearing", [0.0, 10.0])
def test_an_epipole_at_the_principal_point_does_not_stop_the_mpc(bearing):
    # 3 cm from the goal and turned 7 deg: the desired centre is on (0 deg) or crosses
    # (10 deg) the optical axis, where the laws stop
    sc = load_scenario("mpc_visibility")
    b = math.radians(bearing)
    start = PlanarPose(1.0 + 0.03 * math.cos(b), 0.03 * math.sin(b), math.radians(173.0))
    paper = simulate(sc, initial=start, controller="paper", duration_s=5.0)
    assert paper.stop_kind.value in ("epipole_at_principal_point", "integrator_failed")
    res = simulate(sc, initial=start, duration_s=10.0)
    assert res.converged, res.reason
    assert _visible_along(sc.scene, res.poses)
    # the run went through the singularity: an exact epipole de = 1 / rho (px) at or across
    # the principal point between two frames (not across infinity)
    de = np.array([[1.0 / v if v != 0 else math.inf for v in f.rho_exact]
                   for f in res.frames])
    crossed = (de[:-1] * de[1:] <= 0) & (np.maximum(abs(de[:-1]), abs(de[1:])) < 40.0)
    assert crossed.any()


@pytest.mark.parametrize("change, word", [
    ({"mpc": {"horizon": 1}}, "horizon"), ({"mpc": {"horizn": 5}}, "horizon"),
    ({"mpc": {"solver": "snopt"}}, "solver"), ({"mpc": {"margin_deg": -1.0}}, "margin_deg"),
    ({"mpc": {"located_margin_deg": 20.0}}, "located_margin_deg"),
    ({"controller": "lqr"}, "controller"), ({"tracking": "off"}, "tracking"),
    ({"v_max": math.inf}, "v_max")])
def test_bad_options_are_refused(change, word):
    sc = load_scenario("mpc_visibility")
    with pytest.raises(ScenarioError, match=word):
        sc.replace(**change)


def test_a_failed_solve_is_a_failed_frame_not_a_traceback():
    sc = load_scenario("mpc_visibility").replace(mpc={"max_iter": 1}, duration_s=4.0,
                                                 max_failed_frames=3)
    res = simulate(sc)
    assert res.stop_kind.value == "failed_frames", res.reason
    assert "MPC" in res.reason
    failed = [f for f in res.frames if f.mpc_status == "mpc_failed"]
    assert failed and all(f.phase == "idle" for f in failed)


def test_options_from_a_table():
    assert MpcOptions.from_dict({"horizon": 8}).horizon == 8
    assert MpcOptions().solver == "ipopt"


class _AmbiguousFirstFrame:
    """Exact epipoles, the first frame offering a second, false candidate (probing)."""

    name = "ambiguous-first"

    def __init__(self, scenario):
        from epiopt.measurement import make_measurement

        self.model = make_measurement("ideal-sampled", scenario)
        self.frames = 0

    def measure(self, pose):
        from dataclasses import replace

        m = self.model.measure(pose)
        self.frames += 1
        if self.frames == 1 and m.success:
            cands = [(m.rho_a, m.rho_d), (-m.rho_a, -m.rho_d)]
            return replace(m, details={**m.details, "candidates": cands})
        return m


def test_probing_an_ambiguous_first_frame_then_the_mpc():
    sc = _issue_start()
    res = simulate(sc, measurement=_AmbiguousFirstFrame(sc), duration_s=20.0)
    assert res.frames[0].track == "ambiguous"
    assert any(f.phase == "probe" for f in res.frames)
    assert res.converged, res.reason


def test_the_unicycle_through_the_loop():
    # until [servo] robot exists the loop reads getattr(params, "robot", "holonomic")
    sc = load_scenario("mpc_visibility").replace(initial=PlanarPose(1.5, -0.3, 3.0),
                                                 duration_s=40.0)
    object.__setattr__(sc.params, "robot", "unicycle")
    res = simulate(sc)
    assert res.converged, res.reason
    assert {f.phase for f in res.frames} <= {"probe", "uni_command"}
    # no sideways motion: the world velocity along the optical axis at every sample
    lateral = res.controls[:, 0] * np.sin(res.poses[:, 2]) \
        - res.controls[:, 1] * np.cos(res.poses[:, 2])
    assert np.max(np.abs(lateral)) < 1e-9
    assert _visible_along(sc.scene, res.poses)


def test_the_mpc_plans_within_the_leash():
    """A unicycle start of bench_mpc's random set whose MPC plan (keeping both objects in
    view while it turns) left the leash and stopped the run (DIVERGED at 3.7 s) before the
    leash was a constraint of the OCP: it now converges and stays within it."""
    scenario = load_scenario("exp_general_motion").replace(scene=load_scene("default"))
    start = PlanarPose(0.48857643822017516, -0.6308624548657807, math.radians(143.56116374768592))
    res = simulate(scenario, initial=start, measurement="ideal-sampled", tracking="predict",
                   on_failure="stop", max_excursion_m=0.2, v_max=0.25, omega_max=0.5,
                   stop_on_converged=True, tol_position_m=0.01, tol_heading_deg=0.5,
                   duration_s=60.0, robot="unicycle", controller="mpc")
    start_d = math.hypot(start.x - 1.0, start.y)
    assert res.converged, res.reason
    assert res.position_errors.max() <= start_d + 0.2


def _bench_run(start_deg, robot="unicycle", **servo):
    """One run of bench_mpc's ideal rows (experiments/bench_mpc.py, ``LOOP``)."""
    scenario = load_scenario("exp_general_motion").replace(scene=load_scene("default"))
    over = {"measurement": "ideal-sampled", "tracking": "predict", "on_failure": "stop",
            "max_excursion_m": 0.2, "v_max": 0.25, "omega_max": 0.5,
            "stop_on_converged": True, "tol_position_m": 0.01, "tol_heading_deg": 0.5,
            "duration_s": 60.0, "robot": robot, "controller": "mpc", **servo}
    return simulate(scenario, initial=PlanarPose.from_degrees(*start_deg), **over)


def test_the_motion_for_parallax_keeps_the_objects_apart():
    """bench_mpc's unicycle run 78: the objects' images 2.01 px apart at the start; the
    one-frame tracked goal lay behind the robot (an epipole is a line) and the motion for
    parallax backed away, closing the gap below the loop's 2 px (NOT_VISIBLE at 2 s).
    Backing away breaks the MPC's gap constraint, forward does not: it moves forward."""
    start = (1.8523698456022935, 0.5058901236408695, -173.38127985190692)
    res = _bench_run(start)
    assert res.converged, res.reason
    assert res.frames[0].phase == "probe"
    a = math.radians(start[2])
    moved = res.frames[1].pose
    assert (moved.x - start[0]) * math.cos(a) + (moved.y - start[1]) * math.sin(a) > 0.01


@pytest.mark.parametrize("pose", [[1.0, 0.0, math.pi], [1.85, 0.5, math.radians(-173.4)],
                                  [0.5, -0.9, math.radians(123.0)],
                                  [1.5, -1.0, math.radians(150.0)]])
def test_column_extents_are_the_silhouettes_columns(pose):
    # the gap constraints' model of each object's image columns against the bounding box
    # of its exact apparent contour (the yawed football and the sphere)
    scene = load_scene("default")
    cam = scene.camera
    boxes = [v.bbox[:2] for v in scene.visibility(PlanarPose(*pose)).objects]
    np.testing.assert_allclose(column_extents(pose, object_circles(scene), cam.u0, cam.fu),
                               boxes, atol=1e-6, rtol=0)


def test_the_least_gap_is_the_loops():
    default = inspect.signature(Scene.visibility).parameters["min_gap"].default
    assert MIN_GAP_PX == default


def test_the_ocp_keeps_the_objects_images_apart():
    # from bench_mpc's unicycle run 78 (the football's and the sphere's images 2.0 px
    # apart, the loop's least gap): the holonomic OCP widens the gap faster than without
    # the gap constraint, and keeps the least gap (the loop's plus the margin) from the
    # frame it reaches it on; the gaps are the exact contours' (Scene.visibility)
    scene = load_scene("default")
    start = np.array([1.8523698456022935, 0.5058901236408695,
                      math.radians(-173.38127985190692)])
    objects = object_circles(scene)

    def gaps(rows):
        r = MpcController("holonomic", scene.camera, PERIOD, LIMITS, rows).solve(start, GOAL)
        assert r.success and r.slack < 1e-7
        return r, np.array([scene.visibility(PlanarPose(*q)).gaps[(0, 1)] for q in r.path])

    r, kept = gaps(objects)
    _, free = gaps(objects[:1])  # one object: no gap constraint
    assert free[0] == kept[0] == pytest.approx(2.0, abs=0.01)
    assert np.all(kept[1:5] > free[1:5] + 0.3)
    least = MIN_GAP_PX + scene.camera.fu * math.radians(MpcOptions().margin_deg)
    reached = int(np.argmax(kept >= least))
    assert 0 < reached <= 5 and np.all(kept[reached:] >= least)
    assert r.gap_slack > 0  # not at once


def test_a_goal_with_images_closer_than_the_least_gap_stays_reachable():
    # two spheres whose image columns are 1.5 px apart at the goal (below the least gap)
    # while their contours are 12 px apart (one lower in the image): the least gap is the
    # goal's then, and the OCP plans to the goal without slack
    cam = load_scene("default").camera
    scene = Scene(cam, [Sphere(center=(-0.6, 0.0, -0.3), radius=0.08),
                        Sphere(center=(-1.6, 0.22, -0.3), radius=0.08)])
    cols = column_extents(GOAL, object_circles(scene), cam.u0, cam.fu)
    assert 0 < cols[1, 0] - cols[0, 1] < MIN_GAP_PX  # the far sphere on the right
    assert scene.visibility(PlanarPose(*GOAL)).ok
    ctl = MpcController("holonomic", cam, PERIOD, LIMITS, object_circles(scene))
    r = ctl.solve(np.array([1.0, 0.3, math.pi + math.radians(8.0)]), GOAL)
    assert r.success and r.slack < 1e-7 and r.gap_slack < 1e-7
    assert np.hypot(*(r.path[-1, :2] - GOAL[:2])) < 1e-3


def test_the_slack_is_an_exact_penalty():
    """bench_mpc's unicycle run 10: with a slack weight of 1e3 (below the terminal cost's
    pull, about 2 terminal_weight q_position |p - g| = 2e3 /m) the solver paid 1.2 cm of
    the bottom border's slack and the sphere's image left the image at the bottom
    (v 239.2 of 240 px). Every solve now keeps every constraint."""
    res = _bench_run((0.5181218655046678, -0.9331472893491681, 123.15541854186718))
    assert res.converged, res.reason
    solved = [f for f in res.frames if math.isfinite(f.mpc_slack)]
    assert len(solved) > 10 and max(f.mpc_slack for f in solved) < 1e-6
    scene = load_scene("default")
    assert min(image_border_px(scene, PlanarPose(*p)) for p in res.poses) >= 1.0


@pytest.mark.parametrize("radius", [1.0, 0.8])
def test_a_model_with_the_camera_inside_an_object_still_solves(radius):
    # a model of the images may put the camera inside an object's footprint (a radius
    # estimated too large): no column is tangent there, the gap constraint of that pair
    # is left out (it gave NaN and the solve failed) and the view's slack reports it
    scene = load_scene("default")
    rows = object_circles(scene)
    rows[1] = [-0.75, 0.27, -0.33, radius ** 2, 0.0, radius ** 2, 0.0, 0.0, 0.09 ** 2]
    ctl = MpcController("unicycle", scene.camera, PERIOD, LIMITS, rows)
    r = ctl.solve(np.array([0.0, 0.3, math.pi]), GOAL)
    assert r.success, r.status
    assert np.all(np.isfinite(r.path)) and r.slack > 0.1
    assert math.isfinite(ctl.view_violation([0.0, 0.3, math.pi]))


def test_a_solve_stopped_by_its_iteration_limit_acts_only_on_a_feasible_plan():
    """The unicycle 1.3 cm beside the goal (where bench_mpc's image runs ran out of
    iterations). Warm-started from a converged plan, a solve cut short by its iteration
    limit is used when its plan satisfies the constraints: its first predicted pose is
    then the held motion of its first command (CVODES), its commands within the limits.
    A cold solve cut short is a failure (zero command), feasible or not."""
    scene = load_scene("default")
    start, goal = np.array([1.0063, -0.0112, 3.116]), np.array([0.9993, 0.0003, 3.1418])
    used = 0
    for k in (2, 4, 8):
        ctl = MpcController("unicycle", scene.camera, PERIOD, LIMITS, object_circles(scene),
                            options=MpcOptions(max_iter=k))
        cold = ctl.solve(start, goal)
        assert cold.status == "Maximum_Iterations_Exceeded"
        assert not cold.success and cold.command == (0.0, 0.0)
        full = MpcController("unicycle", scene.camera, PERIOD, LIMITS, object_circles(scene))
        assert full.solve(start - [0.002, -0.002, 0.0], goal).success
        full.problem = ctl.problem                           # the same NLP, cut at k
        r = full.solve(start, goal)                          # warm from the converged plan
        if r.status != "Maximum_Iterations_Exceeded":
            continue
        if r.success:
            used += 1
            assert np.allclose(r.path[1], _exact_step("unicycle", start, r.command, PERIOD),
                               atol=1e-3)
            assert np.all(np.abs(r.commands) <= np.array(LIMITS) + 1e-6)
        else:
            assert r.command == (0.0, 0.0)
    assert used >= 1
