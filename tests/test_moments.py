"""Image moments of fitted contours, their interaction matrix, and the final approach on them.

References: the closed-form image of a sphere (the cone of half-angle ``beta = asin(R / D)``
about the direction of its centre, cut by the image plane: an ellipse with semi-axes
``a = sin b cos b / (cos^2 t - sin^2 b)``, ``b = sin b / sqrt(cos^2 t - sin^2 b)`` and
centre at ``(tan(t + b) + tan(t - b)) / 2`` along the radial direction, normalised
units), finite differences of those exact features, and the loop's final errors.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from epiopt.errors import ScenarioError
from epiopt.geometry import Camera, PlanarPose
from epiopt.measurement import IdealSampledMeasurement, make_measurement
from epiopt.moments import (
    MomentsServo,
    camera_coordinates,
    features,
    interaction_matrix,
    spline_moments,
)
from epiopt.pipeline import exact_points, fit_splines
from epiopt.scenario import load_scenario
from epiopt.scene import Scene, Sphere, load_scene
from epiopt.simulation import simulate

CAMERA = Camera(400.0, 380.0, 160.0, 120.0, 320, 240)
POSE = PlanarPose(0.2, -0.1, math.radians(20.0))
SPHERES = [Sphere([1.6, 0.3, -0.25], 0.12), Sphere([1.4, 0.9, -0.3], 0.1)]


def camera_xyz(pose: PlanarPose, centre) -> tuple[float, float, float]:
    """A world point in the camera frame (epiopt.geometry's conventions, written out)."""
    dx, dy, dz = centre[0] - pose.x, centre[1] - pose.y, centre[2]
    ca, sa = math.cos(pose.alpha), math.sin(pose.alpha)
    return dx * sa - dy * ca, -dz, dx * ca + dy * sa


def sphere_image(camera: Camera, xyz, radius: float) -> tuple[float, float, float]:
    """Exact ``(A px^2, u px, v px)`` of a sphere's image (the module docstring's formula)."""
    X, Y, Z = xyz
    D = math.sqrt(X * X + Y * Y + Z * Z)
    theta, beta = math.acos(Z / D), math.asin(radius / D)
    q = math.cos(theta) ** 2 - math.sin(beta) ** 2
    a = math.sin(beta) * math.cos(beta) / q
    b = math.sin(beta) / math.sqrt(q)
    rc = 0.5 * (math.tan(theta + beta) + math.tan(theta - beta))
    rho = math.hypot(X, Y)
    return (math.pi * a * b * camera.fu * camera.fv,
            camera.u0 + camera.fu * rc * X / rho, camera.v0 + camera.fv * rc * Y / rho)


def exact_features(camera, pose, spheres) -> np.ndarray:
    m = [sphere_image(camera, camera_xyz(pose, s.center), s.radius) for s in spheres]
    return features(m, (camera.u0, camera.v0), (camera.fu, camera.fv))


def test_spline_moments_of_exact_sphere_contours_match_the_closed_form():
    scene = Scene(CAMERA, SPHERES)
    splines = fit_splines(exact_points(scene, POSE))
    got = spline_moments(splines)
    for (area, u, v), sphere in zip(got, SPHERES, strict=True):
        xyz = camera_xyz(POSE, sphere.center)
        A, uc, vc = sphere_image(CAMERA, xyz, sphere.radius)
        assert area == pytest.approx(A, rel=1e-4)
        assert (u, v) == pytest.approx((uc, vc), abs=2e-3)
        # the region's centroid is not the centre's projection (what the test can tell)
        proj = (CAMERA.u0 + CAMERA.fu * xyz[0] / xyz[2], CAMERA.v0 + CAMERA.fv * xyz[1] / xyz[2])
        assert math.hypot(u - proj[0], v - proj[1]) > 0.05


def test_interaction_matrix_matches_finite_differences_of_the_exact_features():
    # small spheres: the point-like model is exact to O(beta^2), beta = asin(R / D)
    spheres = [Sphere([1.9, 0.05, -0.05], 0.03), Sphere([1.8, 0.35, -0.08], 0.03)]
    pose = PlanarPose(0.1, 0.0, math.radians(5.0))
    m = [sphere_image(CAMERA, camera_xyz(pose, s.center), s.radius) for s in spheres]
    X, Z = camera_coordinates(pose, [s.center[:2] for s in spheres])
    L = interaction_matrix(m, (CAMERA.u0, CAMERA.v0), (CAMERA.fu, CAMERA.fv), X, Z)
    h = 1e-6
    fd = np.empty_like(L)
    for j in range(3):
        v = np.zeros(3)
        v[j] = h
        ca, sa = math.cos(pose.alpha), math.sin(pose.alpha)
        moved = [PlanarPose(pose.x + k * (v[0] * sa + v[1] * ca),
                            pose.y + k * (-v[0] * ca + v[1] * sa), pose.alpha + k * v[2])
                 for k in (1, -1)]
        fd[:, j] = (exact_features(CAMERA, moved[0], spheres)
                    - exact_features(CAMERA, moved[1], spheres)) / (2 * h)
    scale = np.abs(fd).max(axis=1, keepdims=True)
    rows_u = [0, 3]
    np.testing.assert_allclose(L[rows_u], fd[rows_u], rtol=0, atol=2e-3 * scale.max())
    err = np.abs(L - fd) / scale
    assert err.max() < 2e-3, err
    # the law's sign: a small step of -pinv(L) e reduces the error of a displaced view
    s_star = exact_features(CAMERA, pose, spheres)
    off = PlanarPose(pose.x + 0.01, pose.y - 0.01, pose.alpha + 0.01)
    m_off = [sphere_image(CAMERA, camera_xyz(off, s.center), s.radius) for s in spheres]
    servo = MomentsServo(m, (CAMERA.u0, CAMERA.v0), (CAMERA.fu, CAMERA.fv), gain=1.0)
    servo.points = np.array([s.center[:2] for s in spheres])
    ux, uy, w = servo.command(off, m_off)
    step = PlanarPose(off.x + 0.1 * ux, off.y + 0.1 * uy, off.alpha + 0.1 * w)
    e0 = np.linalg.norm(exact_features(CAMERA, off, spheres) - s_star)
    e1 = np.linalg.norm(exact_features(CAMERA, step, spheres) - s_star)
    assert e1 < 0.95 * e0


@pytest.fixture(scope="module")
def near_goal():
    scenario = load_scenario("exp_general_motion").replace(scene=load_scene("default"))
    d = scenario.params.desired
    start = PlanarPose(d.x + 0.03, d.y - 0.02, d.alpha - math.radians(3.0))
    return scenario.replace(measurement="contours", tracking="predict", on_failure="stop",
                            v_max=None, omega_max=None, max_excursion_m=0.2, initial=start,
                            duration_s=40.0, tol_position_m=1e-4, tol_heading_deg=0.01,
                            stop_on_converged=True)


def test_contour_measurement_passes_the_moments_of_both_views(near_goal):
    model = make_measurement("contours", near_goal)
    np.testing.assert_allclose(model.moments_d, spline_moments(model.splines_d))
    pose = near_goal.params.initial
    meas = model.measure(pose)
    np.testing.assert_allclose(meas.details["moments"],
                               spline_moments(model.views.splines(pose)))


def test_loop_with_contours_converges_on_the_moments_from_near_the_goal(near_goal):
    res = simulate(near_goal, final_cue="moments")
    assert res.converged, res.reason
    assert res.position_error_m <= 1e-4 and res.orientation_error_deg <= 0.01
    assert any("image moments starts" in e["message"] for e in res.events)
    assert "command" in {f.phase for f in res.frames}
    # the same start with the goal cue, for comparison (reported, not asserted: when
    # written, 5.6 mm and 12.8 deg, the tracked goal's bias)
    goal = simulate(near_goal, final_cue="goal")
    print(f"final_cue = goal: {goal.position_error_m:.3g} m, "
          f"{goal.orientation_error_deg:.3g} deg; moments: {res.position_error_m:.3g} m, "
          f"{res.orientation_error_deg:.3g} deg")


def test_mpc_hands_its_final_approach_to_the_moments(near_goal):
    res = simulate(near_goal, controller="mpc", v_max=0.25, omega_max=0.5,
                   final_cue="moments", duration_s=60.0)
    assert res.converged, res.reason
    assert res.position_error_m <= 1e-4 and res.orientation_error_deg <= 0.01
    assert any("image moments starts" in e["message"] for e in res.events)


def test_default_final_cue_is_the_moments_where_they_apply(near_goal):
    assert near_goal.params.final_cue is None
    assert near_goal.params.final_cue_in_use == "moments"
    for changes in ({"measurement": "ideal-sampled"}, {"tracking": "off"},
                    {"robot": "unicycle"}):
        assert near_goal.replace(**changes).params.final_cue_in_use == "goal"
    assert near_goal.replace(final_cue="goal").params.final_cue_in_use == "goal"
    # the unicycle's MPC follows the moments' goal (MomentsServo.goal): moments by default
    uni = near_goal.replace(robot="unicycle", controller="mpc", v_max=0.25, omega_max=0.5)
    assert uni.params.final_cue_in_use == "moments"
    assert uni.replace(final_cue="moments").params.final_cue == "moments"
    # a model without the desired image's moments keeps the goal cue unless asked
    model = IdealSampledMeasurement(near_goal.camera, near_goal.params.desired)
    res = simulate(near_goal, measurement=model, duration_s=1.0)
    assert res.frames and not any("image moments" in e["message"] for e in res.events)


@pytest.mark.parametrize("changes", [
    {"measurement": "ideal-sampled"},
    {"measurement": "ideal"},
    {"tracking": "off"},
    {"robot": "unicycle"},
])
def test_moments_cue_refused_without_contours_a_holonomic_robot_or_tracking(near_goal,
                                                                            changes):
    with pytest.raises(ScenarioError, match="final_cue"):
        near_goal.replace(final_cue="moments", **changes)


def test_unknown_final_cue_and_a_model_without_moments_are_refused(near_goal):
    with pytest.raises(ScenarioError, match="final_cue"):
        near_goal.replace(final_cue="edges")
    model = IdealSampledMeasurement(near_goal.camera, near_goal.params.desired)
    with pytest.raises(ScenarioError, match="moments"):
        simulate(near_goal.replace(final_cue="moments"), measurement=model)


def test_the_moments_goal_is_the_desired_pose_to_second_order():
    # small spheres (the point-like model of the interaction matrix exact to O(beta^2));
    # the objects' positions given exactly: what is tested is the Gauss-Newton step
    spheres = [Sphere([1.9, 0.05, -0.05], 0.03), Sphere([1.7, 0.4, -0.08], 0.03)]
    desired = PlanarPose(0.1, 0.0, math.radians(5.0))

    def moments(pose):
        return [sphere_image(CAMERA, camera_xyz(pose, s.center), s.radius) for s in spheres]

    servo = MomentsServo(moments(desired), (CAMERA.u0, CAMERA.v0), (CAMERA.fu, CAMERA.fv),
                         gain=0.7)
    servo.points = np.array([s.center[:2] for s in spheres])
    errors = []
    for scale in (1.0, 0.5, 0.25):
        pose = PlanarPose(desired.x + 0.04 * scale, desired.y - 0.03 * scale,
                          desired.alpha + math.radians(2.0) * scale)
        g = servo.goal([pose.x, pose.y, pose.alpha], moments(pose))
        offset = math.hypot(pose.x - desired.x, pose.y - desired.y)
        err = math.hypot(g[0] - desired.x, g[1] - desired.y)
        assert err < 0.1 * offset  # most of the offset removed in one step
        assert abs(math.degrees(g[2] - desired.alpha)) < 0.1 * 2.0 * scale
        errors.append(err)
    # second order: halving the offset divides the step's error by about four
    assert errors[1] < 0.35 * errors[0] and errors[2] < 0.35 * errors[1], errors


@pytest.mark.parametrize("offset, near", [
    ((0.0, 0.0, 0.0), True),          # the desired view itself
    ((0.02, -0.01, -2.0), True),      # 2.2 cm, 2 deg: centroids ~15 px, sizes ~2 % off
    ((0.03, -0.02, -3.0), False),     # the near-goal start above: the football 3.5 % small
    ((0.0, 0.0, -6.0), False),        # turned 6 deg: the centroids move ~45 px
    ((-0.15, 0.0, 0.0), False),       # 15 cm nearer the objects: sizes ~9 % larger
])
def test_the_moments_take_over_where_the_view_is_close_to_the_desired_image(near_goal, offset,
                                                                            near):
    """:func:`epiopt.decide._image_near` on the exact contours' moments: within 25 px and
    3 % of the desired image's, object by object (the reference: the poses' offsets from
    the goal, turned into pixels by the camera)."""
    from epiopt.decide import _image_near
    from epiopt.loop import _Run
    from epiopt.measurement import Measurement
    from epiopt.simulation import IntegratorOptions

    model = make_measurement("contours", near_goal)
    run = _Run(near_goal, IntegratorOptions(), sampled=True)
    run.moments = MomentsServo.for_model(model, run.camera, 0.5)
    d = near_goal.params.desired
    dx, dy, da = offset
    pose = PlanarPose(d.x + dx, d.y + dy, d.alpha + math.radians(da))
    meas = model.measure(pose)
    assert _image_near(run, meas) is near
    assert not _image_near(run, Measurement.failure("no contours"))  # no moments: never
