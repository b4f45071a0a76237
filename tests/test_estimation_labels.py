"""Tests of epiopt.estimation.labels: polygon tangent tables and the label objective.

References: exact conic tangents (:func:`epiopt.tangents.conic_tangents`), exact
epipoles and the ratio ``p`` of Section 3.2 (:mod:`epiopt.geometry`), the objective's
definition (module docstring) summed term by term and minimised over ``kappa'`` by
scipy, and the focal-length relation ``p^2 = (1 + fu^2 rho_a^2) / (1 + fu^2 rho_d^2)``
of the design notes (section 5).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from factories import desired_pose, estimation_scene, paper_camera
from scipy import optimize

from epiopt.estimation.charts import scaled_points, t_from_rho
from epiopt.estimation.labels import (
    TangentTable,
    calibrated_kappa,
    label_objective,
    p_from_kappa,
    tangent_table,
    tangent_tables,
)
from epiopt.geometry import circular_pose, inverse_displacements, relative_configuration
from epiopt.tangents import conic_tangents

CAM = paper_camera()
PP = CAM.principal_point
SCENE = estimation_scene()


def test_polygon_tangent_tables_match_exact_conic_tangents():
    a = circular_pose(math.radians(-30), 1.3)
    L = 320.0
    conics = SCENE.apparent_contours(a)
    polys = [scaled_points(c.sample(2000), PP, L) for c in conics]
    rhos = np.array([-0.004, -0.001, 0.0, 0.0015, 0.003])
    table = tangent_table(polys, t_from_rho(rhos, L))
    assert not table.inside.any()
    for i, rho in enumerate(rhos):
        for k, conic in enumerate(conics):
            exact = (conic_tangents(conic.matrix, rho, PP).points - PP) / L
            found = np.column_stack([table.u[i, k], table.v[i, k]])
            dist = np.min(np.hypot(*(found[:, None, :] - exact[None, :, :]).transpose(2, 0, 1)),
                          axis=1) * L
            assert np.all(dist < 0.2), dist  # within a polygon edge (about 0.1 px)
    # an epipole inside a contour is flagged
    centre = (conics[0].center - PP) / L
    inside = tangent_table(polys, [math.atan2(1.0, centre[0])])  # e = (cx, 0): not inside
    assert not inside.inside[0, 0]


def test_an_epipole_inside_a_polygon_has_no_tangent():
    """A square about the principal point contains the epipole at ``t = -pi/2``."""
    square = np.array([[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]])
    far = square + [0.5, 0.0]
    tab = tangent_table([square, far], [-0.5 * math.pi, 0.0])
    np.testing.assert_array_equal(tab.inside, [[True, False], [False, False]])
    np.testing.assert_array_equal(tab.feasible, [False, True])


def _random_table(rng, n, k, *, inside=None) -> TangentTable:
    t = rng.uniform(-1.4, 1.4, n)
    u = rng.uniform(-0.4, 0.4, (n, k, 2))
    v = rng.uniform(-0.4, 0.4, (n, k, 2))
    ins = np.zeros((n, k), bool) if inside is None else inside
    return TangentTable(t, np.zeros((n, k, 2), int), u, v, ins)


def _terms(ta, i, td, j, swap=False):
    """``a_m = v_am D_dm``, ``b_m = v_dm D_am`` for the epipole pair (i, j), term by term."""
    a, b = [], []
    for obj in range(ta.u.shape[1]):
        for end in (0, 1):
            e_d = 1 - end if swap else end
            Da = math.cos(ta.t[i]) - ta.u[i, obj, end] * math.sin(ta.t[i])
            Dd = math.cos(td.t[j]) - td.u[j, obj, e_d] * math.sin(td.t[j])
            a.append(ta.v[i, obj, end] * Dd)
            b.append(td.v[j, obj, e_d] * Da)
    return np.array(a), np.array(b)


def _J(a, b, kappa):
    return np.sum((b - kappa * a) ** 2) / np.sum(b**2 + kappa**2 * a**2)


@pytest.mark.parametrize("sign", [1, -1])
def test_general_objective_is_the_minimum_over_kappa(sign):
    rng = np.random.default_rng(3)
    ta, td = _random_table(rng, 5, 2), _random_table(rng, 4, 2)
    J, kappa = label_objective(ta, td, "general", kappa_sign=sign)
    assert J.shape == kappa.shape == (5, 4)
    for i in range(5):
        for j in range(4):
            a, b = _terms(ta, i, td, j, swap=sign < 0)
            res = optimize.minimize_scalar(lambda x, a=a, b=b: _J(a, b, sign * math.exp(x)),
                                           bounds=(-12.0, 12.0), method="bounded",
                                           options={"xatol": 1e-10})
            assert J[i, j] == pytest.approx(min(res.fun, 1.0), abs=1e-9)
            assert np.all(np.sign(kappa) == sign)
            if J[i, j] < 1.0:
                assert kappa[i, j] == pytest.approx(sign * math.exp(res.x), rel=1e-5)
                assert _J(a, b, kappa[i, j]) == pytest.approx(J[i, j], rel=1e-12, abs=1e-15)


def test_calibrated_and_symmetric_objectives_use_their_known_kappa():
    rng = np.random.default_rng(4)
    ta, td = _random_table(rng, 6, 1), _random_table(rng, 6, 1)
    phi = 1.3
    J, kappa = label_objective(ta, td, "calibrated", phi=phi)
    Je, ke = label_objective(ta, td, "calibrated", phi=phi, outer=False)
    Js, ks = label_objective(ta, td, "symmetric")
    for i in range(6):
        for j in range(6):
            a, b = _terms(ta, i, td, j)
            kref = calibrated_kappa(ta.t[i], td.t[j], phi)
            assert kappa[i, j] == pytest.approx(kref, rel=1e-14)
            assert J[i, j] == pytest.approx(_J(a, b, kref), rel=1e-12)
        a, b = _terms(ta, i, td, i)
        assert Je[i] == pytest.approx(J[i, i], rel=1e-12) and ke[i] == kappa[i, i]
        assert ks[i] == 1.0 and Js[i] == pytest.approx(_J(a, b, 1.0), rel=1e-12)


def test_infeasible_epipoles_have_infinite_objective():
    rng = np.random.default_rng(5)
    ins = np.zeros((3, 2), bool)
    ins[1, 0] = True
    ta, td = _random_table(rng, 3, 2, inside=ins), _random_table(rng, 2, 2)
    for variant, top in (("general", 1.0), ("calibrated", 2.0)):  # 2: kappa' not optimal
        J, _ = label_objective(ta, td, variant)
        assert np.all(np.isinf(J[1])) and np.all(np.isfinite(J[[0, 2]]))
        assert np.all((J[[0, 2]] >= 0.0) & (J[[0, 2]] <= top))


@pytest.mark.parametrize("phi,r", [(-60, 1.5), (-20, 1.2), (15, 1.6)])
def test_calibrated_kappa_is_the_focal_length_relation(phi, r):
    """``kappa' cos t_d / cos t_a = p``, with ``p^2 = (1 + fu^2 rho_a^2)/(1 + fu^2 rho_d^2)``."""
    a, d = circular_pose(math.radians(phi), r), desired_pose()
    ra, rd = inverse_displacements(CAM, a, d)
    p = relative_configuration(a, d)["p"]
    for L in (CAM.fu, 250.0):
        ta, td = float(t_from_rho(ra, L)), float(t_from_rho(rd, L))
        k = float(calibrated_kappa(ta, td, CAM.fu / L))
        assert k * math.cos(td) / math.cos(ta) == pytest.approx(p, rel=1e-12)
        assert float(calibrated_kappa(ta, td, CAM.fu / L, -1)) == -k
    assert float(calibrated_kappa(ta, td, 1.0)) == pytest.approx(1.0, rel=1e-15)


@pytest.mark.parametrize("phi,r", [(-45, 1.4), (-15, 0.9)])
def test_objective_vanishes_at_the_true_epipoles(phi, r):
    """Dense polygons of exact contours at the exact epipoles: ``J ~ 0``, ``kappa' -> p``."""
    a, d = circular_pose(math.radians(phi), r), desired_pose()
    ra, rd = inverse_displacements(CAM, a, d)
    p = relative_configuration(a, d)["p"]
    L = CAM.fu
    pa = [scaled_points(c.sample(4000), PP, L) for c in SCENE.apparent_contours(a)]
    pd = [scaled_points(c.sample(4000), PP, L) for c in SCENE.apparent_contours(d)]
    ta_, td_ = float(t_from_rho(ra, L)), float(t_from_rho(rd, L))
    # the true epipoles and, for contrast, a wrong one in view d
    tab_a = tangent_table(pa, [ta_, ta_])
    tab_d = tangent_table(pd, [td_, td_ + 0.05])
    J, kappa = label_objective(tab_a, tab_d, "general", outer=False)
    # labels are stationary at a tangency point: a vertex next to it errs to second order
    assert J[0] < 1e-10 and J[1] > 1e-6
    assert kappa[0] * math.cos(td_) / math.cos(ta_) == pytest.approx(p, rel=1e-5)
    Jc, _ = label_objective(tab_a, tab_d, "calibrated", phi=1.0, outer=False)
    assert Jc[0] < 1e-10 and Jc[1] > 1e-6


def test_p_from_kappa_is_the_label_scale_of_the_true_configuration():
    """``p`` of Section 3.2 from ``kappa'`` of the calibrated relation, and the limit at
    the principal point."""
    a, d = circular_pose(math.radians(-40), 1.3), desired_pose()
    ra, rd = inverse_displacements(CAM, a, d)
    p = relative_configuration(a, d)["p"]
    ta, td = float(t_from_rho(ra, 300.0)), float(t_from_rho(rd, 300.0))
    k = float(calibrated_kappa(ta, td, CAM.fu / 300.0))
    assert p_from_kappa(k, ta, td) == pytest.approx(p, rel=1e-12)
    assert p_from_kappa(-k, ta, td) == pytest.approx(-p, rel=1e-12)
    assert p_from_kappa(2.0, 0.0, 0.0) == 2.0
    t_pp = math.acos(0.0)  # cos is not exactly 0 at pi/2 in floating point
    assert abs(p_from_kappa(1.0, t_pp, 0.0)) > 1e15
    assert p_from_kappa(-1.0, 0.0, 0.0) == -1.0


def test_one_batch_of_both_views_gives_each_polygons_own_table():
    """tangent_tables (every polygon of both views in one batch, one epipole per view)
    against the exact conic tangents, and against tangent_table of each polygon alone."""
    L = 320.0
    poses = (circular_pose(math.radians(-30), 1.3), desired_pose())
    conics = [SCENE.apparent_contours(p) for p in poses]
    polys = [[scaled_points(c.sample(2000), PP, L) for c in view] for view in conics]
    for rho_a, rho_d in ((-0.003, 0.002), (0.0, -0.001), (0.0015, 0.0)):
        t = (float(t_from_rho(rho_a, L)), float(t_from_rho(rho_d, L)))
        tabs = tangent_tables(polys[0], t[0], polys[1], t[1])
        for view, (tab, rho) in enumerate(zip(tabs, (rho_a, rho_d), strict=True)):
            assert tab.idx.shape == (1, len(polys[view]), 2) and not tab.inside.any()
            np.testing.assert_array_equal(tab.t, [t[view]])
            for k, conic in enumerate(conics[view]):
                exact = (conic_tangents(conic.matrix, rho, PP).points - PP) / L
                found = np.column_stack([tab.u[0, k], tab.v[0, k]])
                dist = np.min(np.hypot(*(found[:, None, :] - exact[None, :, :])
                                       .transpose(2, 0, 1)), axis=1) * L
                assert np.all(dist < 0.2), dist
                alone = tangent_table([polys[view][k]], [t[view]])
                np.testing.assert_array_equal(tab.idx[0, k], alone.idx[0, 0])
    # polygons of different sizes: each view on its own, the same tables
    short = [p[::2] for p in polys[1]]
    ta, td = tangent_tables(polys[0], 0.3, short, -0.2)
    np.testing.assert_array_equal(ta.idx, tangent_table(polys[0], [0.3]).idx)
    np.testing.assert_array_equal(td.idx, tangent_table(short, [-0.2]).idx)
    # an epipole inside a contour of view d only
    square = np.array([[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]])
    ta, td = tangent_tables([square + [0.5, 0.0]], -0.5 * math.pi, [square], -0.5 * math.pi)
    assert not ta.inside[0, 0] and td.inside[0, 0]
