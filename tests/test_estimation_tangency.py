"""Tests of epiopt.estimation.tangency: batched work on the tangency points (ContourSet).

References (independent of the code under test): scipy's B-spline evaluation
(:meth:`epiopt.contours.ClosedBSpline.evaluate`), roots of the tangency condition found
by bracketing on that evaluation, exact epipoles and the sign of ``p``
(:mod:`epiopt.geometry`), and the label ratio ``eta_d / eta_a``, equal for
corresponding tangents (Eq. (10)).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from factories import desired_pose, estimation_scene, exact_splines, paper_camera
from scipy import optimize

from epiopt.contours import fit_closed_bspline
from epiopt.estimation.charts import scaled_points, t_from_rho
from epiopt.estimation.labels import tangent_table
from epiopt.estimation.tangency import ContourSet
from epiopt.geometry import PlanarPose, circular_pose, inverse_displacements, relative_configuration
from epiopt.tangents import conic_tangents

CAM = paper_camera()
PP = CAM.principal_point
SCENE = estimation_scene()
L = CAM.fu
M = 96  # samples per contour, as the estimator's default


def _ellipse(cx, cy, a, b, phi, n=400):
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    c, s = math.cos(phi), math.sin(phi)
    return np.c_[cx + c * a * np.cos(t) - s * b * np.sin(t),
                 cy + s * a * np.cos(t) + c * b * np.sin(t)]


@pytest.fixture(scope="module")
def mixed():
    """Four contours with different numbers of control points, two per view."""
    ells = [(60, 150, 25, 12, 0.4), (230, 170, 18, 30, -0.2), (80, 160, 22, 14, 0.5),
            (250, 180, 20, 26, 1.0)]
    sizes = (12, 24, 16, 32)
    sp = [fit_closed_bspline(_ellipse(*e), n_ctrl=n) for e, n in zip(ells, sizes, strict=True)]
    return ContourSet(sp[:2], sp[2:], [s.sample(M) for s in sp[:2]],
                      [s.sample(M) for s in sp[2:]], PP, L), sp


def test_jet_is_the_spline_of_every_contour(mixed):
    """Contours of different sizes in one batch, parameters outside [0, 1) included."""
    cs, sp = mixed
    rng = np.random.default_rng(2)
    c = np.repeat(np.arange(4), 25)
    s = np.r_[rng.uniform(-2.0, 3.0, 80), np.tile([0.0, 0.5, 1.0, -1.0, 1.0 - 2**-52], 4)]
    jet = cs.jet(c, s)
    assert jet.shape == (3, c.size, 2)
    for der in (0, 1, 2):
        ref = np.array([sp[ci].evaluate(si, der) for ci, si in zip(c, s, strict=True)])
        got = jet[der] * L + (PP if der == 0 else 0.0)
        tol = 1e-12 * max(1.0, float(np.abs(ref).max()))
        np.testing.assert_allclose(got, ref, rtol=0.0, atol=tol)


def test_jet_of_lower_order_is_the_leading_part_of_the_full_jet(mixed):
    cs, _ = mixed
    c = np.repeat(np.arange(4), 5)
    s = np.random.default_rng(3).uniform(-1.0, 2.0, c.size)
    full = cs.jet(c, s)
    for order in (0, 1):
        got = cs.jet(c, s, order)
        assert got.shape == (order + 1, c.size, 2)
        np.testing.assert_array_equal(got, full[: order + 1])


def _g(sp, s, t):
    """Tangency condition ``det[e, x, x']`` from scipy's evaluation (scaled coordinates)."""
    x = (sp.evaluate(s) - np.asarray(PP)) / L
    dx = sp.evaluate(s, 1) / L
    return -math.cos(t) * dx[..., 1] + math.sin(t) * (x[..., 0] * dx[..., 1]
                                                      - x[..., 1] * dx[..., 0])


def _roots(sp, t):
    grid = np.linspace(0.0, 1.0, 4001)
    g = _g(sp, grid, t)
    idx = np.flatnonzero(np.sign(g[:-1]) != np.sign(g[1:]))
    return np.array([optimize.brentq(lambda s: float(_g(sp, s, t)), grid[i], grid[i + 1],
                                     xtol=1e-15) for i in idx])


@pytest.mark.parametrize("rho", [-3e-3, 0.0, 1.2e-3])
def test_refine_converges_to_the_tangency_points(mixed, rho):
    cs, sp = mixed
    t = float(t_from_rho(rho, L))
    polys = [scaled_points(s.sample(M), PP, L) for s in sp]
    tab = tangent_table(polys, [t])
    c = np.repeat(np.arange(4), 2)
    s0 = tab.idx[0].ravel() / M
    tt = np.full(c.size, t)
    for steps, max_step, tol in ((8, 0.05, 1e-12), (3, 0.5 / M, 1e-7)):
        s = cs.refine(c, s0, tt, steps, max_step)
        for k in range(4):
            roots = _roots(sp[k], t)
            assert roots.size == 2  # a convex contour: the two outer tangents
            for si in s[2 * k: 2 * k + 2]:
                d = np.abs((si - roots + 0.5) % 1.0 - 0.5)
                assert d.min() < tol, (k, si, roots)


def test_outer_problems_accepts_outer_tangents_and_names_the_others(mixed):
    cs, sp = mixed
    ta, td = float(t_from_rho(-1e-3, L)), float(t_from_rho(2e-3, L))
    s_a = np.array([_roots(sp[0], ta), _roots(sp[1], ta)])
    s_d = np.array([_roots(sp[2], td), _roots(sp[3], td)])
    assert cs.outer_problems(s_a, s_d, ta, td) == ""
    inner = s_a.copy()
    inner[1, 0] += 0.25  # a point a quarter turn along the contour: the line crosses it
    assert "contour 1 of view a" in cs.outer_problems(inner, s_d, ta, td)
    assert "crosses the contour" in cs.outer_problems(inner, s_d, ta, td)
    near, off = s_a.copy(), s_a.copy()
    near[1, 0] += 1e-3  # the line cuts the contour by less than the tolerance
    off[1, 0] += 0.03   # by more than 0.2 % of its size, less than 2 %
    assert cs.outer_problems(near, s_d, ta, td) == ""
    assert "crosses the contour" in cs.outer_problems(off, s_d, ta, td)
    assert cs.outer_problems(off, s_d, ta, td, tol=2e-2) == ""
    same = s_d.copy()
    same[0, 1] = same[0, 0]
    msg = cs.outer_problems(s_a, same, ta, td)
    assert "contour 0 of view d" in msg and "coincide" in msg


def _labels(sp_list, s, t):
    """Labels ``eta = v / D`` of the points ``s`` (K, 2), scaled coordinates."""
    out = np.empty_like(s)
    for k, sp in enumerate(sp_list):
        x = (sp.evaluate(s[k]) - np.asarray(PP)) / L
        out[k] = x[:, 1] / (math.cos(t) - math.sin(t) * x[:, 0])
    return out


@pytest.mark.parametrize("pose", [circular_pose(math.radians(-30), 1.3),
                                  circular_pose(math.radians(-60), 1.5),
                                  PlanarPose(1.8, 0.05, math.pi + math.radians(4.0))])
def test_pairing_sign_is_the_sign_of_p(pose):
    """At the true epipoles, order the tangents of d by the label ratio (Eq. (10)); the
    orientation of that correspondence is the sign of ``p`` (negative for the last pose)."""
    d = desired_pose()
    ra, rd = inverse_displacements(CAM, pose, d)
    p = relative_configuration(pose, d)["p"]
    sa, sd = exact_splines(SCENE, pose, 24), exact_splines(SCENE, d, 24)
    cs = ContourSet(sa, sd, [s.sample(M) for s in sa], [s.sample(M) for s in sd], PP, L)
    ta, td = float(t_from_rho(ra, L)), float(t_from_rho(rd, L))
    s_a = np.array([_roots(s, ta) for s in sa])
    s_d = np.array([_roots(s, td) for s in sd])
    la, ld = _labels(sa, s_a, ta), _labels(sd, s_d, td)
    for k in range(2):  # the correspondence: the pairing whose two label ratios agree
        same, swap = ld[k] / la[k], ld[k, ::-1] / la[k]
        if abs(swap[0] - swap[1]) < abs(same[0] - same[1]):
            s_d[k] = s_d[k, ::-1]
    assert cs.pairing_sign(s_a, s_d, ta, td) == math.copysign(1, p)
    assert cs.pairing_sign(s_a, s_d[:, ::-1], ta, td) == -math.copysign(1, p)
    mixed_pairs = s_d.copy()
    mixed_pairs[0] = mixed_pairs[0, ::-1]
    assert cs.pairing_sign(s_a, mixed_pairs, ta, td) == 0


def test_tangency_points_are_exact_outer_tangents(general_estimator, ellipsoid_views):
    """The tangency points found are the exact conic tangency points at the estimate."""
    a, d = circular_pose(math.radians(-30), 1.3), desired_pose()
    sa, sd = ellipsoid_views
    res = general_estimator.solve(sa, sd, PP)
    for view, conics, spl, rho in (("a", SCENE.apparent_contours(a), sa, res.rho_a),
                                   ("d", SCENE.apparent_contours(d), sd, res.rho_d)):
        for k, (conic, sp) in enumerate(zip(conics, spl, strict=True)):
            exact = conic_tangents(conic.matrix, rho, PP).points
            found = sp.evaluate(res.tangents[view][k])
            dist = np.min(np.hypot(*(found[:, None, :] - exact[None, :, :]).transpose(2, 0, 1)),
                          axis=1)
            assert np.all(dist < 0.05), (view, k, dist)


def test_contour_set_evaluates_the_same_curves(ellipsoid_views):
    sa, sd = ellipsoid_views
    cs = ContourSet(sa, sd, [s.sample(32) for s in sa], [s.sample(32) for s in sd], PP, 320.0)
    rng = np.random.default_rng(0)
    c = np.repeat(np.arange(4), 3)
    s = rng.uniform(-1.0, 2.0, c.size)
    jet = cs.jet(c, s)
    for i, (ci, si) in enumerate(zip(c, s, strict=True)):
        sp = (sa + sd)[ci]
        np.testing.assert_allclose(jet[0][i] * 320.0 + PP, sp.evaluate(si), atol=1e-9)
        np.testing.assert_allclose(jet[1][i] * 320.0, sp.evaluate(si, 1), rtol=1e-9, atol=1e-7)
        np.testing.assert_allclose(jet[2][i] * 320.0, sp.evaluate(si, 2), rtol=1e-9, atol=1e-5)


def test_the_outer_points_and_their_derivatives_are_the_splines_and_kept_per_solution(mixed):
    cs, sp = mixed
    rng = np.random.default_rng(5)
    s_a, s_d = rng.uniform(0, 1, (2, 2)), rng.uniform(0, 1, (2, 2))
    jet = cs.outer_jet(s_a, s_d, 1)
    assert jet.shape == (2, 8, 2)
    s = np.concatenate([s_a.ravel(), s_d.ravel()])
    for der in (0, 1):
        ref = np.array([sp[c].evaluate(si, der) for c, si in zip(np.repeat(np.arange(4), 2), s,
                                                                 strict=True)])
        got = jet[der] * L + (np.asarray(PP) if der == 0 else 0.0)
        np.testing.assert_allclose(got, ref, atol=1e-9)
    assert cs.outer_points(s_a, s_d) is not None
    np.testing.assert_array_equal(cs.outer_points(s_a, s_d), jet[0])
    assert cs.outer_jet(s_a, s_d, 1).base is jet.base  # kept: not evaluated again
    assert not cs.outer_points(s_a, s_d).flags.writeable
    other = cs.outer_points(s_a + 0.01, s_d)
    assert not np.array_equal(other, jet[0])


def test_the_convexity_of_control_polygons_of_several_sizes_in_one_batch():
    from epiopt.estimation.tangency import _convex_polygons

    a = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    ellipse = np.c_[3 * np.cos(a), np.sin(a)]
    star = np.c_[np.cos(a), np.sin(a)] * np.where(np.arange(12) % 2, 1.0, 0.5)[:, None]
    twice = np.c_[np.cos(2 * a), np.sin(2 * a)]          # every turn one sign, two turns
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]])
    got = _convex_polygons([ellipse, star, square, twice, ellipse[::-1], square[::-1]])
    np.testing.assert_array_equal(got, [True, False, True, False, True, True])


def test_a_splines_convexity_is_found_once(monkeypatch):
    from epiopt.estimation import tangency as tangency_module

    a = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    convex = fit_closed_bspline(_ellipse(60, 150, 25, 12, 0.4), n_ctrl=12)
    bean = fit_closed_bspline(np.c_[160 + 40 * np.cos(a), 120 + 25 * np.sin(a)
                                    - 14 * np.cos(a) ** 2], n_ctrl=16)   # a dent on top
    batches = []
    real = tangency_module._convex_polygons
    monkeypatch.setattr(tangency_module, "_convex_polygons",
                        lambda polys: batches.append(len(polys)) or real(polys))
    first = ContourSet([convex], [bean], [convex.sample(M)], [bean.sample(M)], PP, L)
    again = ContourSet([bean], [convex], [bean.sample(M)], [convex.sample(M)], PP, L)
    np.testing.assert_array_equal(first.convex, [True, False])
    np.testing.assert_array_equal(again.convex, [False, True])
    assert batches == [2]  # the second set's splines were known
    other = fit_closed_bspline(_ellipse(80, 150, 25, 12, 0.4), n_ctrl=12)
    third = ContourSet([other], [bean], [other.sample(M)], [bean.sample(M)], PP, L)
    np.testing.assert_array_equal(third.convex, [True, False])
    assert batches == [2, 1]
