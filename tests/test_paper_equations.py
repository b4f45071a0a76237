"""The paper's equations of Sections 3 and 5, each checked against the exact geometry.

Every test here is a row of the README's "Errata and readings" table. The exact
geometry is ``epiopt.geometry`` (itself checked against projections of the other
camera's centre in ``test_geometry.py``); the printed formulas are typed in below from
the paper, not from the package.

Configurations follow Section 3: the desired camera on a circle of radius ``r`` about
``o``, looking at ``o``; the actual camera rotated by ``-theta`` about ``o`` (so that
``theta = phi_d - phi_a``) and at distance ``p r`` from ``o``, also looking at ``o``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from epiopt import Camera
from epiopt import geometry as g

thetas = st.floats(-3.0, 3.0).filter(lambda t: abs(t) > 1e-3)
ratios = st.floats(0.2, 5.0)
focals = st.floats(50.0, 2000.0)
centres = st.floats(-300.0, 300.0)
phis = st.floats(-math.pi, math.pi)
radii = st.floats(0.2, 5.0)


def configuration(theta, p, r=1.0, phi_d=0.0, centre=(0.0, 0.0)):
    desired = g.circular_pose(phi_d, r, centre)
    actual = g.circular_pose(phi_d - theta, p * r, centre)
    return actual, desired


def assert_proportional(A, B, atol=1e-9):
    """A and B are equal up to a non-zero scale factor (of either sign)."""
    A = np.asarray(A, dtype=float) / np.linalg.norm(A)
    B = np.asarray(B, dtype=float) / np.linalg.norm(B)
    assert min(np.abs(A - B).max(), np.abs(A + B).max()) < atol, (A, B)


# ---------------------------------------------------------------- Section 3.1, Eq. (4)

@settings(max_examples=200, deadline=None)
@given(thetas, phis, radii)
def test_eq4_symmetric_epipoles_hold_as_printed(theta, phi_d, r):
    unit = Camera(1.0, 1.0, 0.0, 0.0)
    actual, desired = configuration(theta, 1.0, r, phi_d)
    e_a, e_d = g.epipoles(unit, actual, desired)
    cot = 1.0 / math.tan(theta / 2.0)  # Eq. (4): e_a = (1/tan(theta/2), 0, 1)
    np.testing.assert_allclose(e_a, [cot, 0.0, 1.0], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(e_d, [-cot, 0.0, 1.0], rtol=1e-9, atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(thetas, phis, radii)
def test_symmetric_essential_matrix_holds_as_printed(theta, phi_d, r):
    actual, desired = configuration(theta, 1.0, r, phi_d)
    c, s = math.cos(theta), math.sin(theta)
    E_printed = [[0, c - 1, 0], [c - 1, 0, s], [0, -s, 0]]  # Section 3.1
    assert_proportional(g.essential_matrix(actual, desired), E_printed)


# ---------------------------------------------------------------- Section 3.2

@settings(max_examples=200, deadline=None)
@given(thetas, ratios, phis, radii)
def test_general_fundamental_matrix_holds_as_printed(theta, p, phi_d, r):
    unit = Camera(1.0, 1.0, 0.0, 0.0)
    actual, desired = configuration(theta, p, r, phi_d)
    beta, gamma = 1.0 / p - math.cos(theta), math.sin(theta)
    c, s = math.cos(theta), math.sin(theta)
    F_printed = [[0, -beta, 0], [beta * c - gamma * s, 0, gamma * c + beta * s], [0, -gamma, 0]]
    assert_proportional(g.fundamental_matrix(unit, actual, desired), F_printed)


def eq6_printed(theta, p):
    """Eq. (6) exactly as printed: (alpha_a, alpha_d)."""
    return (-math.sin(theta) / (1.0 / p - math.cos(theta)),
            math.sin(theta) / (p - math.cos(theta)))


@settings(max_examples=200, deadline=None)
@given(thetas, ratios, phis, radii)
def test_eq6_holds_with_alpha_a_and_alpha_d_exchanged(theta, p, phi_d, r):
    assume(abs(p - math.cos(theta)) > 1e-3 and abs(1 / p - math.cos(theta)) > 1e-3)
    unit = Camera(1.0, 1.0, 0.0, 0.0)
    actual, desired = configuration(theta, p, r, phi_d)
    de_a, de_d = g.epipole_displacements(unit, actual, desired)
    alpha_a, alpha_d = eq6_printed(theta, p)
    # corrected reading: the printed alpha_d is the actual view's epipole and vice versa
    assert de_a == pytest.approx(alpha_d, rel=1e-8, abs=1e-9)
    assert de_d == pytest.approx(alpha_a, rel=1e-8, abs=1e-9)
    # equivalently: the printed formulas hold with theta -> -theta and p -> 1/p
    alt_a, alt_d = eq6_printed(-theta, 1.0 / p)
    assert de_a == pytest.approx(alt_a, rel=1e-8, abs=1e-9)
    assert de_d == pytest.approx(alt_d, rel=1e-8, abs=1e-9)


def test_eq6_as_printed_is_wrong_and_contradicts_eq4():
    unit = Camera(1.0, 1.0, 0.0, 0.0)
    theta, p = 0.6, 1.5
    actual, desired = configuration(theta, p)
    de_a, _ = g.epipole_displacements(unit, actual, desired)
    alpha_a, _ = eq6_printed(theta, p)
    assert abs(de_a - alpha_a) > 0.1
    # at p = 1 the printed alpha_a is -cot(theta/2), against Eq. (4)'s +cot(theta/2)
    assert eq6_printed(theta, 1.0)[0] == pytest.approx(-1.0 / math.tan(theta / 2))


@settings(max_examples=200, deadline=None)
@given(thetas, ratios, focals, focals, centres, centres, phis)
def test_eq7_eq8_remarks_2_and_3(theta, p, fu, fv, u0, v0, phi_d):
    """Eq. (7) with the corrected alpha: e = (fu alpha + u0, v0, 1); Eq. (8): de = fu alpha."""
    assume(abs(p - math.cos(theta)) > 1e-3 and abs(1 / p - math.cos(theta)) > 1e-3)
    camera = Camera(fu, fv, u0, v0)
    actual, desired = configuration(theta, p, 1.0, phi_d)
    alpha_d_printed, alpha_a_printed = eq6_printed(theta, p)  # exchanged (see above)
    e_a, e_d = g.epipoles(camera, actual, desired)
    np.testing.assert_allclose(e_a, [fu * alpha_a_printed + u0, v0, 1.0], rtol=1e-8, atol=1e-7)
    np.testing.assert_allclose(e_d, [fu * alpha_d_printed + u0, v0, 1.0], rtol=1e-8, atol=1e-7)
    de_a, de_d = g.epipole_displacements(camera, actual, desired)
    assert de_a == pytest.approx(fu * alpha_a_printed, rel=1e-8, abs=1e-7)
    # Remark 3: symmetric displacements for p = 1, whatever K
    sa, sd = g.epipole_displacements(camera, *configuration(theta, 1.0, 1.0, phi_d))
    assert sa == pytest.approx(-sd, rel=1e-9)


# ---------------------------------------------------------------- relations (12), (17)

def measures(theta, p, fu=1.0):
    camera = Camera(fu, fu, 0.0, 0.0)
    actual, desired = configuration(theta, p)
    return g.symmetry_measures(*g.inverse_displacements(camera, actual, desired))


@settings(max_examples=300, deadline=None)
@given(thetas, ratios)
def test_closed_forms_of_m_a_and_m_s(theta, p):
    m_a, m_s = measures(theta, p)
    s = math.sin(theta)
    assert m_a == pytest.approx((p - 1.0 / p) / s, rel=1e-8, abs=1e-9)
    assert m_s == pytest.approx((p + 1.0 / p - 2.0 * math.cos(theta)) / s, rel=1e-8, abs=1e-9)


@settings(max_examples=300, deadline=None)
@given(thetas, ratios)
def test_relation_12_holds_only_for_negative_theta(theta, p):
    """Eq. (12): m_a = 0 iff r_tilde = 0 holds; 'm_a r_tilde <= 0' needs sin(theta) < 0.

    Corrected, for either side of the goal: m_a * r_tilde * sign(m_s) >= 0 (equivalently
    m_a r_tilde sin(theta) >= 0), for every p > 0 and 0 < |theta| < pi.
    """
    r_tilde = p - 1.0  # r_act - r_des with r_des = 1
    m_a, m_s = measures(theta, p)
    assert (abs(m_a) < 1e-12) == (abs(r_tilde) < 1e-12) or abs(r_tilde) < 1e-6
    assert m_a * r_tilde * math.copysign(1.0, m_s) >= -1e-15
    if abs(r_tilde) > 1e-6:
        assert (m_a * r_tilde <= 0) == (math.sin(theta) < 0)


@settings(max_examples=300, deadline=None)
@given(thetas, ratios)
def test_relation_17_holds_with_the_opposite_sign(theta, p):
    """Eq. (17) 'm_s (phi_a - phi_d) >= 0' is reversed in this convention, for all p > 0.

    With theta = phi_d - phi_a: m_s (phi_a - phi_d) <= 0, i.e. m_s * theta >= 0; m_s = 0
    only in the limit theta -> 0 with p = 1 (m_s -> infinity for p != 1).
    """
    m_a, m_s = measures(theta, p)
    phi_a_minus_phi_d = -theta
    assert m_s * phi_a_minus_phi_d < 0
    assert m_s * theta > 0


def test_relation_17_m_s_vanishes_at_the_goal_on_the_circle():
    values = [abs(measures(t, 1.0)[1]) for t in (0.5, 0.1, 0.01, 0.001)]  # m_s = 2 tan(theta/2)
    assert all(b < a for a, b in zip(values, values[1:]))
    assert values[-1] == pytest.approx(2 * math.tan(0.0005), rel=1e-6)
    # off the circle (p != 1) m_s grows without bound as theta -> 0
    assert abs(measures(1e-4, 1.2)[1]) > 100.0


def test_eq16_law_converges_as_printed():
    """Eq. (16) phi_dot = lambda / w with w = de_a (symmetric case): phi_a moves toward phi_d.

    theta = phi_d - phi_a; 1/w = tan(theta/2)/fu has the sign of theta on either side.
    """
    camera = Camera(400.0, 400.0, 160.0, 120.0)
    for theta in (-2.0, -0.5, -0.01, 0.01, 0.5, 2.0):
        actual, desired = configuration(theta, 1.0)
        w, _ = g.epipole_displacements(camera, actual, desired)
        assert (1.0 / w) * theta > 0
        assert 1.0 / w == pytest.approx(math.tan(theta / 2) / camera.fu, rel=1e-9)
