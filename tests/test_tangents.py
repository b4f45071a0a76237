"""Tests of epiopt.tangents: epipolar tangents from a horizon point to closed contours.

References: closed-form tangents to a circle, the exact geometry of ellipses (conic
matrices from Conic.from_ellipse, itself checked against the parametric curve in
test_scene.py; point-on-conic, supporting lines), dense samples of the true
curves (extreme line directions from e), and agreement of the spline and conic methods.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from epiopt.contours import fit_closed_bspline
from epiopt.errors import ContourError
from epiopt.scene import Conic
from epiopt.tangents import conic_tangents, tangent_parameters

PP = np.array([160.0, 120.0])  # principal point of a 320 x 240 image


# ---------------------------------------------------------------------------------------
# exact curves (independent of the package)
# ---------------------------------------------------------------------------------------
def ellipse_conic(cx, cy, a, b, phi):
    """3x3 point-conic matrix of the ellipse (pixels): x^T C x = 0 on it, < 0 inside."""
    return Conic.from_ellipse(cx, cy, a, b, phi).matrix


def ellipse_points(cx, cy, a, b, phi, n, t0=0.0):
    t = t0 + np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    c, s = math.cos(phi), math.sin(phi)
    x, y = a * np.cos(t), b * np.sin(t)
    return np.c_[cx + c * x - s * y, cy + s * x + c * y]


def bean_points(n, *, cx=150.0, cy=150.0, a=35.0, b=20.0, dent=12.0, shift=0.25):
    """A kidney shape: an ellipse whose top (small v) is pushed in off-centre."""
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    d = np.angle(np.exp(1j * (t + np.pi / 2 - shift)))
    return np.c_[cx + a * np.cos(t), cy + b * np.sin(t) + dent * np.exp(-(d / 0.45) ** 2)]


def e_outside(c, rho, margin):
    """e = (1, 0, rho) (centred) outside the ellipse: conic value > margin in 1/a^2 units."""
    t = np.array([[1.0, 0.0, PP[0]], [0.0, 1.0, PP[1]], [0.0, 0.0, 1.0]])
    cc = t.T @ c @ t
    e = np.array([1.0, 0.0, rho])
    return e @ cc @ e > margin * rho**2


@st.composite
def ellipse_and_epipole(draw, cu, cv, a, ratio, e_u):
    """An ellipse ``(cx, cy, a, b, phi)`` (pixels, centre ``cu, cv`` from the principal
    point) and the inverse displacement of a horizon point at ``+-e_u`` px or at infinity.

    Each argument is the ``(low, high)`` range of its quantity; ``b = a * ratio``.
    """
    a_ = draw(st.floats(*a))
    ell = (PP[0] + draw(st.floats(*cu)), PP[1] + draw(st.floats(*cv)), a_,
           a_ * draw(st.floats(*ratio)), draw(st.floats(-math.pi, math.pi)))
    e = draw(st.floats(*e_u))
    sign = draw(st.sampled_from([-1.0, 1.0]))
    return ell, 0.0 if draw(st.booleans()) else sign / e


def line_through(rho, point_pix):
    """Homogeneous centred line through e = (1, 0, rho) and a pixel point."""
    x = np.r_[np.asarray(point_pix, float) - PP, 1.0]
    return np.cross([1.0, 0.0, rho], x)


def signed_offsets(line, points_pix):
    """Signed distances (pixels) of points from a line; positive on the +v side."""
    x = np.c_[np.asarray(points_pix, float) - PP, np.ones(len(points_pix))]
    d = x @ line / math.hypot(line[0], line[1])
    return d * np.sign(line[1]) if line[1] != 0 else d


def ellipse_offsets(ell, line):
    """Exact (min, max) signed distance of the ellipse's points from a line (+v side +)."""
    cx, cy, a, b, phi = ell
    c, s = math.cos(phi), math.sin(phi)
    r = np.array([[c, -s], [s, c]])
    a_inv = r @ np.diag([a**2, b**2]) @ r.T  # support function: sqrt(n^T A^-1 n)
    n = np.asarray(line[:2], float)
    scale = np.linalg.norm(n) * (np.sign(line[1]) if line[1] != 0 else 1.0)
    mid = (n @ (np.array([cx, cy]) - PP) + line[2]) / scale
    half = math.sqrt(n @ a_inv @ n) / abs(scale)
    return mid - half, mid + half


def intercept_label(line):
    """Label of a line: v where it meets the vertical u = 0 through the principal point."""
    p = np.cross(line, [1.0, 0.0, 0.0])
    return p[1] / p[2]


def circle_labels(cu, cv, r, rho):
    """Closed-form labels of the two tangents from e to a circle (centred coordinates)."""
    if rho == 0.0:
        return np.array([cv - r, cv + r])
    e = 1.0 / rho
    # lines v = m (u - E) at distance r from (cu, cv); label eta = v(0) = -m E
    qa, qb, qc = (cu - e) ** 2 - r**2, -2.0 * (cu - e) * cv, cv**2 - r**2
    m = np.roots([qa, qb, qc])
    return np.sort(-m * e)


# ---------------------------------------------------------------------------------------
# exact conic tangents
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("rho", [0.0, 1 / 400, -1 / 250, 1 / 90, -1 / 120])
def test_conic_tangents_to_a_circle_match_closed_form(rho):
    cu, cv, r = 30.0, 40.0, 18.0
    c = ellipse_conic(PP[0] + cu, PP[1] + cv, r, r, 0.0)
    ct = conic_tangents(c, rho, PP)
    np.testing.assert_allclose(np.sort(ct.labels), circle_labels(cu, cv, r, rho), rtol=1e-10)
    # tangency points on the circle, at the right distance along the line
    np.testing.assert_allclose(np.hypot(*(ct.points - PP - [cu, cv]).T), r, rtol=1e-10)


@settings(max_examples=60, deadline=None)
@given(geometry=ellipse_and_epipole(cu=(-120, 120), cv=(-80, 80), a=(8, 40), ratio=(0.3, 1.0),
                                    e_u=(20, 3000)))
def test_conic_tangents_are_supporting_lines(geometry):
    ell, inv_e = geometry
    c = ellipse_conic(*ell)
    assume(e_outside(c, inv_e, 0.05))
    ct = conic_tangents(c, inv_e, PP)
    below = []
    for point, label in zip(ct.points, ct.labels, strict=True):
        line = line_through(inv_e, point)
        x = np.r_[point, 1.0]
        # on the conic, and the line passes through e (by construction of line_through)
        assert abs(x @ c @ x) < 1e-9 * np.abs(c).max() * np.abs(x).max() ** 2
        if abs(label) < 1e6:  # labels of (near-)vertical lines are ill-conditioned
            np.testing.assert_allclose(label, intercept_label(line), rtol=1e-8, atol=1e-8)
        lo, hi = ellipse_offsets(ell, line)
        # a supporting line: the whole ellipse on one side of it, touching it
        assert min(abs(lo), abs(hi)) < 1e-8 * max(1.0, abs(hi - lo))
        below.append(abs(lo) < abs(hi))
    if below[0] != below[1]:
        assert below == [True, False]  # (upper, lower): the ellipse below the upper line
    nv = [normal_towards(ell, inv_e, p) for p in ct.points]
    assert nv[0] >= nv[1] - 1e-12


def normal_towards(ell, rho, point_pix):
    """v-component of the unit normal of the line (e, point) pointing towards the ellipse."""
    line = line_through(rho, point_pix)
    n = line[:2] / math.hypot(line[0], line[1])
    centre = np.r_[np.array(ell[:2]) - PP, 1.0]
    return n[1] * math.copysign(1.0, line @ centre)


def test_conic_rejects_inside_and_bad_conics():
    c = ellipse_conic(170.0, 125.0, 30.0, 20.0, 0.2)
    with pytest.raises(ContourError, match="inside"):
        conic_tangents(c, 1 / 10.0, PP)  # e at u = 170 px: inside
    with pytest.raises(ContourError):
        conic_tangents(np.diag([1.0, -1.0, 1.0]), 0.0, PP)  # hyperbola
    with pytest.raises(ContourError):
        conic_tangents(np.diag([1.0, 1.0, 1.0]), 0.0, PP)  # no real points
    with pytest.raises(ContourError):
        conic_tangents(np.full((3, 3), np.nan), 0.0, PP)
    with pytest.raises(ContourError):
        conic_tangents(c, float("nan"), PP)
    with pytest.raises(ContourError):
        conic_tangents(c, 0.0, (1.0, 2.0, 3.0))


# ---------------------------------------------------------------------------------------
# spline tangents against the exact ones
# ---------------------------------------------------------------------------------------
def _fit_error(spline, ell):
    """Max distance (px) of the spline from the exact ellipse (via the conic's gradient)."""
    c = ellipse_conic(*ell)
    x = np.c_[spline.sample(4000), np.ones(4000)]
    val = np.einsum("ij,jk,ik->i", x, c, x)
    grad = 2 * (x @ c)[:, :2]
    return float(np.max(np.abs(val) / np.hypot(*grad.T)))  # Sampson distance


def _check_spline_against_conic(ell, inv_e):
    c = ellipse_conic(*ell)
    sp = fit_closed_bspline(ellipse_points(*ell, 400), n_ctrl=48)
    delta = _fit_error(sp, ell) + 1e-6
    ts = tangent_parameters(sp, inv_e, PP)
    ct = conic_tangents(c, inv_e, PP)
    assert len(ts.s) == 2  # a convex contour has exactly two tangents from outside
    for k in range(2):
        # the spline's tangent line supports the exact ellipse to the fit accuracy
        lo, hi = ellipse_offsets(ell, line_through(inv_e, ts.outer_points[k]))
        assert min(abs(lo), abs(hi)) < 2 * delta
        # the exact tangency point lies on the spline's tangent line
        d = signed_offsets(line_through(inv_e, ts.outer_points[k]), ct.points[k : k + 1])
        assert abs(d[0]) < 3 * delta
    # (upper, lower) by the normal towards the contour, as for the exact conic
    nv = [normal_towards(ell, inv_e, p) for p in ts.outer_points]
    assert nv[0] >= nv[1] - 1e-6
    # labels: the line offset delta is magnified at u = 0 by the lever about e
    for k in range(2):
        p = ct.points[k] - PP
        # d eta = |E| d / (E - u)^2 * (offset at the tangency point), E = 1 / rho,
        # d = |p - e|; written without 1/rho
        den = (1.0 - inv_e * p[0]) ** 2
        if den > 1e-12 and math.isfinite(ct.labels[k]):  # not a vertical line
            lever = math.hypot(inv_e * p[0] - 1.0, inv_e * p[1]) / den
            assert abs(ts.outer_labels[k] - ct.labels[k]) < 3 * delta * lever + 1e-9


@settings(max_examples=40, deadline=None)
@given(geometry=ellipse_and_epipole(cu=(-100, 100), cv=(-70, 70), a=(10, 40), ratio=(0.4, 1.0),
                                    e_u=(30, 3000)))
def test_spline_tangents_agree_with_conic(geometry):
    ell, inv_e = geometry
    assume(e_outside(ellipse_conic(*ell), inv_e, 0.3))  # e well outside the ellipse
    _check_spline_against_conic(ell, inv_e)


def test_spline_tangents_agree_with_conic_seeded_sweep():
    """The same check on 100 seeded random geometries (coverage hypothesis may skip)."""
    rng = np.random.default_rng(20240601)
    done = 0
    while done < 100:
        a = rng.uniform(10, 40)
        ell = (PP[0] + rng.uniform(-100, 100), PP[1] + rng.uniform(-70, 70), a,
               a * rng.uniform(0.4, 1.0), rng.uniform(-math.pi, math.pi))
        inv_e = 0.0 if rng.random() < 0.1 else rng.choice([-1, 1]) / rng.uniform(30, 3000)
        if not e_outside(ellipse_conic(*ell), inv_e, 0.3):
            continue
        _check_spline_against_conic(ell, inv_e)
        done += 1


def test_tangent_set_contents_and_rho_zero():
    ell = (200.0, 170.0, 30.0, 14.0, 0.4)
    sp = fit_closed_bspline(ellipse_points(*ell, 400), n_ctrl=32)
    ts = tangent_parameters(sp, 0.0, PP)
    assert np.all((ts.s >= 0) & (ts.s < 1)) and np.all(np.diff(ts.s) > 0)
    np.testing.assert_allclose(ts.points, sp.evaluate(ts.s), atol=1e-12)
    # at rho = 0 the tangents are horizontal: v' = 0 and label = v - v0
    assert np.abs(sp.evaluate(ts.s, 1)[:, 1]).max() < 1e-8 * np.abs(sp.evaluate(ts.s, 1)).max()
    np.testing.assert_allclose(ts.labels, ts.points[:, 1] - PP[1], atol=1e-12)
    v = sp.sample(200000)[:, 1]
    np.testing.assert_allclose(ts.outer_labels, [v.min() - PP[1], v.max() - PP[1]], atol=1e-6)
    # the exact extremes of the ellipse: cy -+ sqrt(a^2 sin^2 phi + b^2 cos^2 phi)
    half = math.hypot(ell[2] * math.sin(ell[4]), ell[3] * math.cos(ell[4]))
    np.testing.assert_allclose(ts.outer_labels, [ell[1] - half - PP[1], ell[1] + half - PP[1]],
                               atol=0.01)
    # continuity at infinity: a tiny rho of either sign gives the same lines
    for tiny in (1e-13, -1e-13):
        np.testing.assert_allclose(tangent_parameters(sp, tiny, PP).outer_labels,
                                   ts.outer_labels, atol=1e-8)
    assert ts.to_dict()["outer_labels"] == ts.outer_labels.tolist()


def test_labels_of_both_signs_and_negative_rho():
    # an object straddling the horizon, left of the principal point, e far right and left
    ell = (100.0, 122.0, 25.0, 18.0, -0.3)
    sp = fit_closed_bspline(ellipse_points(*ell, 400), n_ctrl=32)
    c = ellipse_conic(*ell)
    for rho in (1 / 600.0, -1 / 600.0, -1 / 20.0):
        ts = tangent_parameters(sp, rho, PP)
        ct = conic_tangents(c, rho, PP)
        if rho == -1 / 20.0:
            # e (u = 140 px) between the object and the principal point: the lines cross
            # over at e, the upper tangent meets u = u0 below the horizon
            assert ts.outer_labels[1] < 0 < ts.outer_labels[0]
        else:
            assert ts.outer_labels[0] < 0 < ts.outer_labels[1]  # upper above the horizon
        np.testing.assert_allclose(ts.outer_labels, ct.labels, atol=0.05)
        # g(s) = -v' + rho (u v' - v u') vanishes at every reported root
        x = sp.evaluate(ts.s) - PP
        dx = sp.evaluate(ts.s, 1)
        g = -dx[:, 1] + rho * (x[:, 0] * dx[:, 1] - x[:, 1] * dx[:, 0])
        assert np.abs(g).max() < 1e-9 * np.abs(dx).max()
        # labels: intercepts of the lines through e with u = 0
        for p, lab in zip(ts.points, ts.labels, strict=True):
            np.testing.assert_allclose(lab, intercept_label(line_through(rho, p)), rtol=1e-9)


def test_upper_and_lower_are_geometric():
    ell = (120.0, 180.0, 28.0, 16.0, 0.5)  # below the horizon, u from about 95 to 145 px
    sp = fit_closed_bspline(ellipse_points(*ell, 400), n_ctrl=32)
    dense = sp.sample(20000)
    # e far right, e far left: one line above the contour, one below
    for rho in (1 / 500.0, -1 / 300.0):
        ts = tangent_parameters(sp, rho, PP)
        up = signed_offsets(line_through(rho, ts.outer_points[0]), dense)
        lo = signed_offsets(line_through(rho, ts.outer_points[1]), dense)
        assert up.min() > -1e-6  # the contour lies below the upper line
        assert lo.max() < 1e-6  # and above the lower one
        ct = conic_tangents(ellipse_conic(*ell), rho, PP)
        np.testing.assert_allclose(ts.outer_points, ct.points, atol=0.5)
    # e straight above the contour (u = 140 px): both lines have it below; the upper
    # one is the flatter (its normal towards the contour is closer to +v)
    rho = -1 / 20.0
    ts = tangent_parameters(sp, rho, PP)
    for p in ts.outer_points:
        assert signed_offsets(line_through(rho, p), dense).min() > -1e-6
    nv = [normal_towards(ell, rho, p) for p in ts.outer_points]
    assert nv[0] > nv[1]
    ct = conic_tangents(ellipse_conic(*ell), rho, PP)
    np.testing.assert_allclose(ts.outer_points, ct.points, atol=0.5)


# ---------------------------------------------------------------------------------------
# non-convex contours
# ---------------------------------------------------------------------------------------
def _extreme_lines(rho, points_pix):
    """Outermost lines through e from a dense sample: the extreme directions (radians)."""
    x = np.asarray(points_pix, float) - PP
    if rho == 0.0:
        return None
    d = x - [1.0 / rho, 0.0]
    ang = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    return ang.min(), ang.max()


@pytest.mark.parametrize("rho", [0.0, 1 / 400.0, -1 / 150.0, 1 / 60.0])
def test_bean_returns_the_outer_two(rho):
    pts = bean_points(600)
    sp = fit_closed_bspline(pts, n_ctrl=48)
    truth = bean_points(200000)
    ts = tangent_parameters(sp, rho, PP)
    if rho == 0.0:
        assert len(ts.s) == 4  # two lobes, the bottom of the dent, the bottom
        np.testing.assert_allclose(
            ts.outer_labels, [truth[:, 1].min() - PP[1], truth[:, 1].max() - PP[1]], atol=0.02)
    else:
        assert len(ts.s) >= 4
        ref = np.array(_extreme_lines(rho, truth))
        d = ts.outer_points - PP - [1.0 / rho, 0.0]
        ang = np.arctan2(d[:, 1], d[:, 0])
        gap = np.abs(np.angle(np.exp(1j * (ang[:, None] - ref[None, :]))))
        # each outer tangent is one of the two extreme directions, and both are found
        assert gap.min(axis=1).max() < 1e-3 and gap.min(axis=0).max() < 1e-3
    # both outer lines support the whole contour
    up = signed_offsets(line_through(rho, ts.outer_points[0]), truth)
    lo_ = signed_offsets(line_through(rho, ts.outer_points[1]), truth)
    assert up.min() > -0.02 and lo_.max() < 0.02


def test_coarse_grid_still_finds_the_outer_tangents():
    sp = fit_closed_bspline(bean_points(600), n_ctrl=48)
    ref = tangent_parameters(sp, 1 / 300.0, PP)
    for k in (16, 24, 40, 64):
        ts = tangent_parameters(sp, 1 / 300.0, PP, samples=k)
        np.testing.assert_allclose(ts.outer_labels, ref.outer_labels, atol=1e-6)


def test_epipole_inside_or_on_the_contour_raises():
    ell = (170.0, 125.0, 30.0, 20.0, 0.2)
    sp = fit_closed_bspline(ellipse_points(*ell, 300), n_ctrl=24)
    with pytest.raises(ContourError, match="inside"):
        tangent_parameters(sp, 1 / 10.0, PP)
    # e exactly on the contour: the curve point where it crosses the horizon
    s = np.linspace(0, 1, 2001)
    v = sp.evaluate(s)[:, 1] - PP[1]
    i = np.flatnonzero(np.sign(v[:-1]) != np.sign(v[1:]))[0]
    s_on = brentq(lambda t: sp.evaluate(t)[1] - PP[1], s[i], s[i + 1], xtol=1e-15)
    u_on = sp.evaluate(s_on)[0] - PP[0]
    with pytest.raises(ContourError):
        tangent_parameters(sp, 1 / u_on, PP)
    with pytest.raises(ContourError):
        tangent_parameters(sp, float("inf"), PP)
    with pytest.raises(ContourError):
        tangent_parameters(ell, 0.0, PP)


def test_the_one_tangency_formula_in_every_chart():
    """det[e, x, x'] written out as a 3x3 determinant (independent), in three charts."""
    import casadi as ca

    from epiopt.tangents import label_denominator, tangency

    rng = np.random.default_rng(3)
    for _ in range(20):
        u, v, du, dv, c, s = rng.normal(size=6)
        det = np.linalg.det(np.array([[c, u, du], [0.0, v, dv], [s, 1.0, 0.0]]))
        assert tangency(u, v, du, dv, c, s) == pytest.approx(det, abs=1e-12)
        # the label: the line through e and x meets u = 0 at v c / D
        D = label_denominator(u, c, s)
        e, x = np.array([c, 0.0, s]), np.array([u, v, 1.0])
        line = np.cross(e, x)
        assert -line[2] / line[1] == pytest.approx(v * c / D, rel=1e-9)
    X = ca.SX.sym("X", 6)
    f = ca.Function("f", [X], [tangency(*ca.vertsplit(X))])
    assert float(f([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])) == pytest.approx(tangency(1, 2, 3, 4, 5, 6))
