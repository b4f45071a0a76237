"""Tests of epiopt.estimation.starts: the IPOPT starts from a coarse grid of epipoles.

References: exact epipoles (:func:`epiopt.geometry.inverse_displacements`) of exact
apparent contours (:mod:`epiopt.scene`), and closed-form zeros and minima of simple
gridded functions.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from factories import desired_pose, estimation_scene, paper_camera

from epiopt.estimation.charts import angle_distance_deg, scaled_points, stretch_t, t_from_rho
from epiopt.estimation.starts import _crossings, _local_minima, grid_starts
from epiopt.geometry import circular_pose, inverse_displacements

CAM = paper_camera()
PP = CAM.principal_point
SCENE = estimation_scene()
L = CAM.fu


def _polygons(pose):
    return [scaled_points(c.sample(96), PP, L) for c in SCENE.apparent_contours(pose)]


def _psi_error_deg(t, rho_true):
    """Distance between the direction of angle ``t`` and the true one, degrees."""
    return float(angle_distance_deg(90.0 - math.degrees(t),
                                    90.0 - math.degrees(float(t_from_rho(rho_true, L)))))


@pytest.mark.parametrize("phi,r", [(-60, 1.5), (-20, 1.2), (-5, 1.0)])
@pytest.mark.parametrize("variant", ["general", "calibrated"])
def test_a_start_lies_near_the_true_epipoles(phi, r, variant):
    a, d = circular_pose(math.radians(phi), r), desired_pose()
    ra, rd = inverse_displacements(CAM, a, d)
    starts, info = grid_starts(_polygons(a), _polygons(d), variant, n_grid=48, n_starts=6)
    assert 1 <= len(starts) <= 6
    assert info["n_cells"] == 48 * 48 and 0 < info["n_feasible"] <= info["n_cells"]
    err = min(max(_psi_error_deg(s.t_a, ra), _psi_error_deg(s.t_d, rd)) for s in starts)
    assert err < 2.0, err
    objectives = [s.objective for s in starts]
    assert objectives == sorted(objectives) and objectives[-1] < 0.5
    for s in starts:
        assert s.idx_a.shape == s.idx_d.shape == (2, 2) and s.sign == 1
        assert -0.5 * math.pi <= s.t_a <= 0.5 * math.pi


def test_starts_are_distinct_in_grid_angle():
    a, d = circular_pose(math.radians(-30), 1.3), desired_pose()
    stretch, sep = 2.5, 10.0
    starts, _ = grid_starts(_polygons(a), _polygons(d), "general", n_grid=48, n_starts=8,
                            min_sep_deg=sep, stretch=stretch, kappa_sign=0)
    assert len(starts) >= 2
    grid = [(math.degrees(float(stretch_t(s.t_a, 1.0 / stretch))),
             math.degrees(float(stretch_t(s.t_d, 1.0 / stretch))), s.sign) for s in starts]
    for i in range(len(grid)):
        for j in range(i):
            if grid[i][2] == grid[j][2]:
                assert max(angle_distance_deg(grid[i][0], grid[j][0]),
                           angle_distance_deg(grid[i][1], grid[j][1])) >= sep - 1e-9


def test_symmetric_starts_are_on_the_symmetric_line():
    a, d = circular_pose(math.radians(-30)), desired_pose()  # on the paper's circle: p = 1
    ra, _ = inverse_displacements(CAM, a, d)
    starts, info = grid_starts(_polygons(a), _polygons(d), "symmetric", n_grid=48, n_starts=4)
    assert info["n_cells"] == 8 * 48
    assert starts and all(s.t_d == -s.t_a and s.kappa == 1.0 for s in starts)
    assert min(_psi_error_deg(s.t_a, ra) for s in starts) < 1.0


def test_crossings_of_linear_functions_are_exact():
    """The bilinear model is exact for functions linear in the grid coordinates."""
    i, j = np.meshgrid(np.arange(8.0), np.arange(9.0), indexing="ij")
    F = (i - 2.3) + 0.5 * (j - 4.6)
    G = (i - 2.3) - 2.0 * (j - 4.6)
    pts = _crossings(F, G, np.ones_like(F, bool))
    np.testing.assert_allclose(pts, [[2.3, 4.6]], atol=1e-12)
    none = _crossings(F, G, (i < 2) | (i > 3))  # the crossing's cell is infeasible
    assert none.shape == (0, 2)


def test_local_minima_wrap_around_the_periodic_grid():
    """A minimum at the grid's corner is found through the wrapped neighbours."""
    n = 24
    g = 2 * math.pi * np.arange(n) / n
    J = 2.0 - np.cos(g[:, None] - g[0]) - np.cos(g[None, :] - g[n - 1])
    J[12, 12] = -1.0  # a second, deeper pit
    assert _local_minima(J, 4) == [(12, 12), (0, n - 1)]  # no more: the edges wrap
    J1 = 2.0 - np.cos(g - g[n - 1])
    assert _local_minima(J1, 3) == [(n - 1,)]
    assert _local_minima(np.full((4, 4), np.inf), 3) == []
