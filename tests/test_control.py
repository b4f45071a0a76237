"""Control laws of Section 5 (epiopt.control) against closed forms and hand derivations.

References used here, independent of the code under test:

* the closed forms of the README (this package's convention), derived by hand:
  ``m_a = (p - 1/p) / (fu sin theta)``, ``m_s = (p + 1/p - 2 cos theta) / (fu sin theta)``,
  and on the circle ``rho_a = 1/w = tan(theta/2) / fu`` (Eq. (4));
* Eq. (15) as printed, for the circle about the origin;
* the time derivative of the pose relation above Eq. (18), taken by finite differences.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from epiopt import Camera, PlanarPose, ScenarioError
from epiopt import control as c
from epiopt import geometry as g

thetas = st.floats(0.05, 3.0).flatmap(lambda t: st.sampled_from([t, -t]))
ratios = st.floats(0.2, 5.0).filter(lambda p: abs(p - 1.0) > 1e-3)
focals = st.floats(0.5, 2000.0)


def closed_form_measures(theta, p, fu):
    s = math.sin(theta)
    return (p - 1 / p) / (fu * s), (p + 1 / p - 2 * math.cos(theta)) / (fu * s)


def configuration(theta, p, r=1.0, phi_d=0.0):
    """Desired on the circle at phi_d, actual at phi_d - theta, distance p r, both looking at o."""
    return g.circular_pose(phi_d - theta, p * r), g.circular_pose(phi_d, r)


# ---------------------------------------------------------------- Eq. (13)

@settings(max_examples=200, deadline=None)
@given(thetas, ratios, focals)
def test_translation_law_moves_r_tilde_toward_zero_on_both_sides(theta, p, fu):
    m_a, m_s = closed_form_measures(theta, p, fu)
    r_tilde = p - 1.0  # r_des = 1
    v = c.translation_speed(m_a, m_s, 30.0)
    # moving forward by v along the optical axis: r_tilde_dot = -v
    assert -v * r_tilde < 0
    # the printed law (13) converges only for sin(theta) < 0 in this convention
    v_paper = c.translation_speed(m_a, m_s, 30.0, law="paper")
    assert (-v_paper * r_tilde < 0) == (math.sin(theta) < 0)
    # 'side' equals 'sign' when the side is the sign of m_s
    assert c.translation_speed(m_a, m_s, 30.0, "side", math.copysign(1, m_s)) == v


def test_translation_speed_from_geometry_matches_closed_form():
    camera = Camera(400.0, 400.0, 160.0, 120.0)
    for theta, p in ((1.0, 2.0), (-1.0, 2.0), (0.4, 0.5), (-2.5, 0.7)):
        actual, desired = configuration(theta, p)
        m_a, m_s = g.symmetry_measures(*g.inverse_displacements(camera, actual, desired))
        ref_a, ref_s = closed_form_measures(theta, p, 400.0)
        assert (m_a, m_s) == pytest.approx((ref_a, ref_s), rel=1e-9)
        # |v| = lambda_t |m_a| (the paper's magnitude), sign from m_s
        assert abs(c.translation_speed(m_a, m_s, 30.0)) == pytest.approx(30 * abs(ref_a))


def test_translation_velocity_is_along_the_optical_axis():
    ux, uy, w = c.translation_velocity(math.radians(120.0), 0.3)
    assert (ux, uy, w) == pytest.approx((0.3 * math.cos(2 * math.pi / 3),
                                         0.3 * math.sin(2 * math.pi / 3), 0.0))


# ---------------------------------------------------------------- Eq. (15)-(16)

@settings(max_examples=100, deadline=None)
@given(thetas, focals)
def test_eq16_rate_is_lambda_over_w_and_converges_from_both_sides(theta, fu):
    camera = Camera(fu, fu, 0.0, 0.0)
    actual, desired = configuration(theta, 1.0)
    rho_a, _ = g.inverse_displacements(camera, actual, desired)
    phi_dot = c.circular_rate(rho_a, 20.0)
    assert phi_dot == pytest.approx(20.0 * math.tan(theta / 2) / fu, rel=1e-9)  # 1/w, Eq. (4)
    assert phi_dot * theta > 0  # phi_a moves toward phi_d = phi_a + theta


def test_circular_velocity_is_eq15_on_the_circle_about_the_origin():
    r, phi, phi_dot = 1.3, 0.7, -0.25
    pose = g.circular_pose(phi, r)  # Eq. (14)
    ux, uy, w = c.circular_velocity(pose.alpha, r, phi_dot)
    X, Y = r * math.cos(phi), r * math.sin(phi)
    assert (ux, uy, w) == pytest.approx((-Y * phi_dot, X * phi_dot, phi_dot))  # Eq. (15)


def test_pi_variant_adds_the_integral_term():
    assert c.circular_rate(0.01, 20.0, integral=0.5, lambda_i=2.0) == pytest.approx(1.2)
    r_dot, psi_dot = c.unknown_radius_rates(0.0, 0.02, 1.0, 10.0, integral=0.5, lambda_i=2.0)
    assert psi_dot == pytest.approx(10.0 * 0.02 + 2.0 * 0.5)


# ---------------------------------------------------------------- Eq. (18)-(19)

def test_unknown_radius_pose_with_exact_radius_is_the_circle_eq14():
    phi_i, r = -1.1, 1.0
    ci = g.circular_pose(phi_i, r)
    for psi in (0.0, 0.3, 1.0, -0.5):
        x, y, a = c.unknown_radius_pose(phi_i, (ci.x, ci.y), r, psi)
        ref = g.circular_pose(phi_i + psi, r)
        assert (x, y, a) == pytest.approx((ref.x, ref.y, ref.alpha), abs=1e-12)


@pytest.mark.parametrize("r_hat,psi,r_dot,psi_dot", [(2.0, 0.3, 0.1, -0.2), (0.5, -1.0, -0.3, 0.4),
                                                     (0.0, 0.2, 0.5, 0.1)])
def test_eq18_is_the_time_derivative_of_the_pose_relation(r_hat, psi, r_dot, psi_dot):
    phi_i = -2.0
    xy_i = (0.3, -0.9)
    h = 1e-6

    def pose(t):
        return np.array(c.unknown_radius_pose(phi_i, xy_i, r_hat + r_dot * t, psi + psi_dot * t))

    fd = (pose(h) - pose(-h)) / (2 * h)
    vel = c.unknown_radius_velocity(phi_i, r_hat, psi, r_dot, psi_dot)
    np.testing.assert_allclose(vel, fd, atol=1e-8)


def test_the_camera_of_eq18_looks_at_the_centre_estimate():
    phi_i, xy_i, r_hat, psi = 0.4, np.array([0.9, 0.4]), 2.5, 0.6
    o_hat = xy_i - r_hat * np.array([math.cos(phi_i), math.sin(phi_i)])
    x, y, a = c.unknown_radius_pose(phi_i, xy_i, r_hat, psi)
    to_centre = o_hat - np.array([x, y])
    assert np.linalg.norm(to_centre) == pytest.approx(r_hat)
    assert math.atan2(to_centre[1], to_centre[0]) == pytest.approx(g.wrap_angle(a))


@settings(max_examples=100, deadline=None)
@given(thetas, focals)
def test_psi_law_turns_toward_the_goal_and_the_printed_sign_turns_away(theta, fu):
    """On the circle m_s = 2/w: psi_dot = lambda_a m_s converges; Eq. (19) as printed diverges."""
    m_a, m_s = closed_form_measures(theta, 1.0, fu)
    assert m_s == pytest.approx(2 * math.tan(theta / 2) / fu, rel=1e-9)
    _, psi_dot = c.unknown_radius_rates(m_a, m_s, 1.0, 0.1)
    _, psi_dot_paper = c.unknown_radius_rates(m_a, m_s, 1.0, 0.1, law="paper")
    assert psi_dot * theta > 0
    assert psi_dot_paper * theta < 0
    # and Eq. (16) (lambda / w) has the sign of the corrected law, not of the printed (19)
    assert c.circular_rate(math.tan(theta / 2) / fu, 1.0) * psi_dot > 0


@pytest.mark.parametrize("delta_deg", [60.0, -60.0, 100.0, -30.0])
def test_radius_law_points_toward_r_early_in_the_circular_phase(delta_deg):
    """From c_i on the circle: r_hat_dot (r_hat - r) < 0, psi_dot Delta > 0 for psi <= Delta/4.

    (Later in the phase, beyond the line where the desired centre crosses the actual
    optical axis, the radius law can point the wrong way: see the basin maps.)
    """
    delta = math.radians(delta_deg)
    phi_i = -delta
    ci, desired = g.circular_pose(phi_i), g.circular_pose(0.0)
    unit = Camera(1.0, 1.0, 0.0, 0.0)
    for frac in (0.05, 0.15, 0.25):
        for r_hat in (0.3, 0.5, 0.8, 1.25, 2.0, 3.0):
            pose = PlanarPose(*c.unknown_radius_pose(phi_i, (ci.x, ci.y), r_hat, frac * delta))
            ra, rd = g.inverse_displacements(unit, pose, desired)
            r_dot, psi_dot = c.unknown_radius_rates(ra + rd, ra - rd, 1.0, 0.1)
            assert r_dot * (r_hat - 1.0) < 0, (frac, r_hat)
            assert psi_dot * delta > 0, (frac, r_hat)


def test_smoothed_sign_tends_to_the_sign():
    assert c.translation_speed(1.0, 1e3, 1.0, sign_eps=1e-3) == pytest.approx(1.0, rel=1e-5)
    assert c.translation_speed(1.0, -1e-6, 1.0, sign_eps=1e-3) == pytest.approx(-1e-3, rel=1e-2)
    assert c.translation_speed(1.0, 0.0, 1.0) == 0.0


def test_symbolic_and_numeric_paths_agree():
    m_a, m_s, alpha, r_hat, psi = (ca.SX.sym(n) for n in ("m_a", "m_s", "alpha", "r", "psi"))
    for law in ("sign", "paper"):
        rates = c.unknown_radius_rates(m_a, m_s, 50.0, 10.0, law=law, sign_eps=1e-3)
        vel = c.unknown_radius_velocity(0.3, r_hat, psi, *rates)
        v = c.translation_speed(m_a, m_s, 30.0, law=law)
        f = ca.Function("f", [m_a, m_s, r_hat, psi, alpha],
                        [ca.vertcat(*rates, *vel, *c.translation_velocity(alpha, v))])
        args = (0.002, -0.004, 1.7, 0.4, 2.0)
        num_rates = c.unknown_radius_rates(*args[:2], 50.0, 10.0, law=law, sign_eps=1e-3)
        num_vel = c.unknown_radius_velocity(0.3, args[2], args[3], *num_rates)
        num_v = c.translation_speed(*args[:2], 30.0, law=law)
        ref = [*num_rates, *num_vel, *c.translation_velocity(args[4], num_v)]
        np.testing.assert_allclose(np.array(f(*args)).ravel(), ref, rtol=1e-12)


# ---------------------------------------------------------------- saturation

@settings(max_examples=100, deadline=None)
@given(st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5))
def test_saturation_scales_within_the_limits(ux, uy, w):
    k = c.saturation_scale(ux, uy, w, v_max=0.5, omega_max=0.3)
    assert 0 < k <= 1
    assert math.hypot(k * ux, k * uy) <= 0.5 + 1e-12
    assert abs(k * w) <= 0.3 + 1e-12
    if math.hypot(ux, uy) <= 0.5 and abs(w) <= 0.3:
        assert k == 1.0
    else:  # the binding limit is met exactly
        assert max(math.hypot(k * ux, k * uy) / 0.5, abs(k * w) / 0.3) == pytest.approx(1.0)
    assert c.saturation_scale(ux, uy, w) == 1.0


# ---------------------------------------------------------------- supervisor and parameters

def test_supervisor_switches_once_on_the_stated_condition():
    sup = c.Supervisor(c.ControlParams(switch_tol=0.01))
    assert sup.update(0.0, 0.5, 1.0) == "translation"
    assert sup.update(0.4, 0.02, 1.0) == "translation"  # |m_a| = 0.02 > 0.01 |m_s|
    assert sup.update(0.8, -0.009, 1.0) == "circular_unknown"
    assert sup.switch_time == 0.8
    assert sup.update(1.2, 5.0, 1.0) == "circular_unknown"  # never switches back
    known = c.Supervisor(c.ControlParams(radius=1.0, skip_translation=True))
    assert known.update(0.0, 5.0, -1.0) == "circular"
    assert known.switch_time == 0.0 and known.side == -1.0


def test_aligned_case_detection():
    assert c.is_aligned(math.inf, -math.inf, 1.0)
    assert c.is_aligned(2.0, 1.5, 1.0)  # both |de| <= 1 px
    assert not c.is_aligned(2.0, 0.5, 1.0)
    assert not c.is_aligned(0.0, 0.0, 1.0)


@pytest.mark.parametrize("field", ["lambda_t", "lambda_", "lambda_r", "lambda_a"])
def test_gains_of_the_wrong_sign_are_rejected(field):
    with pytest.raises(ScenarioError, match=field):
        c.ControlParams(**{field: -1.0})
    with pytest.raises(ScenarioError, match=field):
        c.ControlParams(**{field: 0.0})


def test_bad_parameters_are_rejected():
    with pytest.raises(ScenarioError, match="law"):
        c.ControlParams(law="flipped")
    with pytest.raises(ScenarioError, match="radius"):
        c.ControlParams(radius=-1.0)
    with pytest.raises(ScenarioError, match="r_hat0"):
        c.ControlParams(r_hat0=math.nan)
    with pytest.raises(ScenarioError, match="lambda_i"):
        c.ControlParams(lambda_i=-0.1)
    with pytest.raises(ScenarioError, match="v_max"):
        c.ControlParams(v_max=0.0)
