"""The unicycle's three-step epipole law (epiopt.unicycle) against the geometry.

References are independent of the law's own derivation: the epipoles come from
:func:`epiopt.geometry.epipole_displacements` (Eq. (7)-(8)) at poses moved by the
unicycle's kinematics (:func:`epiopt.robots.world_velocity`), differentiated by central
differences or compared with closed forms of straight-line motion.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from epiopt import geometry as geo
from epiopt.errors import ScenarioError
from epiopt.geometry import Camera, PlanarPose
from epiopt.robots import world_velocity
from epiopt.unicycle import (
    UnicycleParams,
    UnicycleSupervisor,
    alignment_command,
    bearings,
    claimed_start,
    oriented_bearing,
    rotation_error,
    rotation_rate,
    translation_command,
)

CAMERA = Camera(400.0, 400.0, 160.0, 120.0, 320, 240)
GOAL = PlanarPose.from_degrees(1.0, 0.0, 180.0)


def random_poses(n: int, seed: int = 3) -> list[PlanarPose]:
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        r, t, a = rng.uniform(0.4, 1.5), rng.uniform(-math.pi, math.pi), rng.uniform(-3, 3)
        pose = PlanarPose(GOAL.x + r * math.cos(t), GOAL.y + r * math.sin(t), a)
        de = geo.epipole_displacements(CAMERA, pose, GOAL)
        if all(math.isfinite(v) and abs(v) < 5e3 for v in de):  # away from the image plane
            out.append(pose)
    return out


def moved(pose: PlanarPose, v: float, w: float, dt: float) -> PlanarPose:
    """The pose after ``dt`` under a constant unicycle command (exact arc)."""
    if abs(w) < 1e-14:
        dx, dy, _ = world_velocity("unicycle", pose.alpha, (v, 0.0))
        return PlanarPose(pose.x + dx * dt, pose.y + dy * dt, pose.alpha)
    a1 = pose.alpha + w * dt
    return PlanarPose(pose.x + v / w * (math.sin(a1) - math.sin(pose.alpha)),
                      pose.y - v / w * (math.cos(a1) - math.cos(pose.alpha)), a1)


def rates(pose: PlanarPose, v: float, w: float, h: float = 1e-6):
    """Central-difference rates of the epipoles (px/s) under (v, omega)."""
    plus = geo.epipole_displacements(CAMERA, moved(pose, v, w, h), GOAL)
    minus = geo.epipole_displacements(CAMERA, moved(pose, v, w, -h), GOAL)
    return [(p - m) / (2 * h) for p, m in zip(plus, minus)]


def phis(pose: PlanarPose):
    return bearings(*(c for pair in geo.baseline_in_camera(pose, GOAL) for c in pair))


# ---------------------------------------------------------------- conventions

@pytest.mark.parametrize("pose", random_poses(8))
def test_the_bearings_give_the_epipoles_of_the_geometry(pose):
    phi_a, phi_d = phis(pose)
    de_a, de_d = geo.epipole_displacements(CAMERA, pose, GOAL)
    assert CAMERA.fu * math.tan(phi_a) == pytest.approx(de_a, rel=1e-9)
    assert CAMERA.fu * math.tan(phi_d) == pytest.approx(de_d, rel=1e-9)
    # phi_a = phi_d - theta + pi, theta = alpha_d - alpha_a (epiopt's)
    theta = GOAL.alpha - pose.alpha
    assert math.remainder(phi_a - (phi_d - theta + math.pi), 2 * math.pi) == pytest.approx(
        0.0, abs=1e-12)


@pytest.mark.parametrize("pose", random_poses(6, seed=5))
def test_oriented_bearing_recovers_the_bearing_from_rho_and_the_side(pose):
    (xa, za), (xd, zd) = geo.baseline_in_camera(pose, GOAL)
    rho_a, rho_d = geo.inverse_displacements(CAMERA, pose, GOAL)
    for rho, z, phi in ((rho_a, za, phis(pose)[0]), (rho_d, zd, phis(pose)[1])):
        got = oriented_bearing(rho, 1 if z > 0 else -1, CAMERA.fu)
        assert math.remainder(got - phi, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


# ---------------------------------------------------------------- kinematics

@pytest.mark.parametrize("pose", random_poses(6, seed=7))
def test_pure_rotation_moves_only_the_actual_epipole(pose):
    w = 0.3
    de_a_dot, de_d_dot = rates(pose, 0.0, w)
    phi_a, _ = phis(pose)
    assert de_d_dot == pytest.approx(0.0, abs=1e-6)
    # e_a = fu tan(phi_a0 + omega t): de_a/dt = fu omega / cos^2(phi_a)
    assert de_a_dot == pytest.approx(CAMERA.fu * w / math.cos(phi_a) ** 2, rel=1e-6)


@pytest.mark.parametrize("pose", random_poses(6, seed=9))
def test_pure_forward_motion_follows_the_closed_forms(pose):
    (xa, za), (xd, zd) = geo.baseline_in_camera(pose, GOAL)
    theta = GOAL.alpha - pose.alpha
    for s in (0.05, 0.2, -0.1):
        de_a, de_d = geo.epipole_displacements(CAMERA, moved(pose, s, 0.0, 1.0), GOAL)
        assert de_a == pytest.approx(CAMERA.fu * xa / (za - s), rel=1e-9)
        assert de_d == pytest.approx(
            CAMERA.fu * (xd + s * math.sin(theta)) / (zd + s * math.cos(theta)), rel=1e-9)


@pytest.mark.parametrize("pose", random_poses(6, seed=11))
def test_bearing_rates_of_the_module_docstring(pose):
    v, w, h = 0.2, -0.1, 1e-6
    phi_a, phi_d = phis(pose)
    d = math.hypot(pose.x - GOAL.x, pose.y - GOAL.y)
    plus, minus = phis(moved(pose, v, w, h)), phis(moved(pose, v, w, -h))
    dphi = [math.remainder(p - m, 2 * math.pi) / (2 * h) for p, m in zip(plus, minus)]
    assert dphi[0] == pytest.approx(w + v / d * math.sin(phi_a), rel=1e-6, abs=1e-9)
    assert dphi[1] == pytest.approx(v / d * math.sin(phi_a), rel=1e-6, abs=1e-9)
    d_plus = math.hypot(moved(pose, v, w, h).x - GOAL.x, moved(pose, v, w, h).y - GOAL.y)
    d_minus = math.hypot(moved(pose, v, w, -h).x - GOAL.x, moved(pose, v, w, -h).y - GOAL.y)
    assert (d_plus - d_minus) / (2 * h) == pytest.approx(-v * math.cos(phi_a), rel=1e-6)


# ---------------------------------------------------------------- the laws

def test_step_1_error_decays_at_the_gain_along_an_exact_rotation():
    k = 0.5
    pose = PlanarPose.from_degrees(2.0, -0.4, 90.0)
    phi_a, phi_d = phis(pose)
    e0 = rotation_error(phi_a, phi_d)
    assert abs(e0) > 0.5
    # integrate omega = rotation_rate(...) on the true geometry (RK4, small steps)
    t, dt, errors = 0.0, 0.01, []
    x, y = pose.x, pose.y

    def f(a):
        return rotation_rate(*phis(PlanarPose(x, y, a)), k)

    while t < 20.0 - 1e-12:
        a = pose.alpha
        k1 = f(a)
        k2 = f(a + dt / 2 * k1)
        k3 = f(a + dt / 2 * k2)
        k4 = f(a + dt * k3)
        pose = PlanarPose(pose.x, pose.y, a + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4))
        t += dt
        errors.append((t, rotation_error(*phis(pose))))
    for t, e in errors[::100]:
        assert e == pytest.approx(e0 * math.exp(-k * t), rel=1e-6)
    # the target is the symmetric configuration: e_a = -e_d (m_a = 0)
    rho_a, rho_d = geo.inverse_displacements(CAMERA, pose, GOAL)
    assert abs(rho_a + rho_d) < 1e-3 * abs(rho_a)


@pytest.mark.parametrize("pose", random_poses(8, seed=13))
def test_step_2_linearises_both_epipoles_when_the_distance_is_known(pose):
    k = 0.3
    phi_a, phi_d = phis(pose)
    d = math.hypot(pose.x - GOAL.x, pose.y - GOAL.y)
    v, w = alignment_command(phi_a, phi_d, k, d)
    de = geo.epipole_displacements(CAMERA, pose, GOAL)
    dde = rates(pose, v, w)
    assert dde[0] == pytest.approx(-k * de[0], rel=1e-5, abs=1e-6)
    assert dde[1] == pytest.approx(-k * de[1], rel=1e-5, abs=1e-6)


def test_step_2_turn_rate_does_not_depend_on_the_assumed_distance():
    for d_hat in (0.2, 1.0, 5.0):
        _, w = alignment_command(2.0, 0.7, 0.3, d_hat)
        assert w == pytest.approx(0.3 * (math.sin(0.7) * math.cos(0.7)
                                         - math.sin(2.0) * math.cos(2.0)))


def test_step_3_drives_the_depth_and_the_heading_error_to_zero():
    v, w = translation_command(0.4, math.radians(3.0) + 2 * math.pi, 0.5)
    assert (v, w) == pytest.approx((0.2, -0.5 * math.radians(3.0)))


def test_the_laws_take_casadi_expressions():
    a, d = ca.SX.sym("a"), ca.SX.sym("d")
    f = ca.Function("f", [a, d], [*alignment_command(a, d, 0.3, 1.0), rotation_rate(a, d, 0.5)])
    got = [float(x) for x in f(2.0, 0.7)]
    assert got[:2] == pytest.approx(list(alignment_command(2.0, 0.7, 0.3, 1.0)))
    assert got[2] == pytest.approx(rotation_rate(2.0, 0.7, 0.5))


# ---------------------------------------------------------------- supervisor, claims

def test_the_supervisor_runs_the_steps_once_in_order():
    sup = UnicycleSupervisor(UnicycleParams())
    assert sup.update(0.0, 0.3, 0.2) == "uni_rotate"
    assert sup.update(1.0, math.pi - 0.2, 0.2) == "uni_align"  # symmetric
    assert sup.update(2.0, 0.3, 0.2) == "uni_align"  # never back
    assert sup.update(3.0, math.pi - 1e-5, 1e-5) == "uni_translate"
    assert sup.switch_times == {"uni_rotate": 0.0, "uni_align": 1.0, "uni_translate": 3.0}


def test_claimed_start_excludes_the_side_of_the_desired_camera():
    # beside the desired camera (phi_d = +-90 deg): e_d at infinity, step 2 rests there
    assert not claimed_start(PlanarPose.from_degrees(1.0, 0.8, 40.0), GOAL)
    assert claimed_start(PlanarPose.from_degrees(2.0, -0.15, 165.0), GOAL)
    assert claimed_start(PlanarPose.from_degrees(0.2, 0.3, 10.0), GOAL)


# ---------------------------------------------------------------- bad input

@pytest.mark.parametrize("table, word", [
    ({"k_rotate": -1.0}, "k_rotate"), ({"gain": 1.0}, "gain"),
    ({"align_tol_deg": 60.0}, "align_tol_deg"), ({"distance_m": "far"}, "distance_m"),
])
def test_bad_unicycle_options_are_refused(table, word):
    with pytest.raises(ScenarioError, match=word):
        UnicycleParams.from_table(table)


def test_an_unoriented_bearing_is_refused():
    with pytest.raises(ScenarioError, match="front"):
        oriented_bearing(0.01, 0, 400.0)
    with pytest.raises(ScenarioError, match="front"):
        oriented_bearing(math.nan, 1, 400.0)


@pytest.mark.parametrize("phi_d", [0.3, 1.4, 2.0, -2.8])
def test_the_symmetric_term_vanishes_on_step_1s_target(phi_d):
    phi_a = math.pi - phi_d  # the symmetric configuration
    plain = alignment_command(phi_a, phi_d, 0.3, 0.8)
    held = alignment_command(phi_a, phi_d, 0.3, 0.8, k_symmetric=2.0)
    assert held == pytest.approx(plain, abs=1e-12)
    off = alignment_command(phi_a + 0.1, phi_d, 0.3, 0.8, k_symmetric=2.0)
    assert off[1] == pytest.approx(alignment_command(phi_a + 0.1, phi_d, 0.3, 0.8)[1] - 0.2)
