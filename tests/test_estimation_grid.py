"""Tests of the grid-search baseline (epiopt.estimation.grid).

Its polygon tangents and objective are tested in ``tests/test_estimation_labels.py``.

References: exact epipoles (:func:`epiopt.geometry.inverse_displacements`) and the NLP
estimator (agreement between methods, to the grid's resolution).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from factories import (
    circular_scene,
    desired_pose,
    estimate_error,
    estimation_scene,
    exact_splines,
    paper_camera,
)

from epiopt.errors import EstimationError
from epiopt.estimation import EpipoleEstimator, EstimatorOptions, grid_search
from epiopt.geometry import PlanarPose, circular_pose, inverse_displacements

CAM = paper_camera()
PP = CAM.principal_point
SCENE = estimation_scene()


@pytest.fixture(scope="module")
def views():
    a, d = circular_pose(math.radians(-30), 1.3), desired_pose()
    return a, d, exact_splines(SCENE, a), exact_splines(SCENE, d)


@pytest.mark.parametrize("res_deg", [2.0, 1.0, 0.5])
def test_grid_error_is_within_its_resolution(views, res_deg):
    a, d, sa, sd = views
    truth = inverse_displacements(CAM, a, d)
    res = grid_search(sa, sd, PP, resolution=res_deg, focal=CAM.fu)
    assert res.success and res.method == "grid" and res.starts[0].status == "grid"
    assert res.starts[0].x0["n_cells"] == round(180 / res_deg) ** 2
    assert estimate_error(res, truth) <= 0.5 * res_deg + 0.02


def test_grid_agrees_with_the_nlp(views):
    a, d, sa, sd = views
    nlp = EpipoleEstimator(2).solve(sa, sd, PP, focal=CAM.fu)
    grid = EpipoleEstimator(2, method="grid",
                            options=EstimatorOptions(grid_resolution=0.5)).solve(
        sa, sd, PP, focal=CAM.fu)
    assert grid.success and nlp.success
    assert estimate_error(grid, (nlp.rho_a, nlp.rho_d)) <= 0.5
    assert grid.kappa == pytest.approx(nlp.kappa, rel=0.02)
    assert grid.tangents["a"].shape == (2, 2)


def test_grid_on_polygons_calibrated_and_symmetric():
    d = desired_pose()
    a = circular_pose(math.radians(-30), 1.3)
    truth = inverse_displacements(CAM, a, d)
    polys_a = [c.sample(512) for c in SCENE.apparent_contours(a)]
    polys_d = [c.sample(512) for c in SCENE.apparent_contours(d)]
    res = grid_search(polys_a, polys_d, PP, resolution=0.5, focal=CAM.fu, calibrated=True)
    assert res.success and res.variant == "calibrated"
    assert estimate_error(res, truth) <= 0.5
    assert "a_vertex" in res.tangents and "a" not in res.tangents  # polygons: vertices
    a = circular_pose(math.radians(-20))
    truth = inverse_displacements(CAM, a, d)
    sc = circular_scene()
    sym = grid_search([c.sample(512) for c in sc.apparent_contours(a)],
                      [c.sample(512) for c in sc.apparent_contours(d)], PP,
                      resolution=0.05, focal=CAM.fu, symmetric=True)
    assert sym.success and sym.rho_d == -sym.rho_a
    assert estimate_error(sym, truth) <= 0.05


def test_grid_covers_the_principal_point_and_negative_p():
    """The angle grid is periodic through the principal point (aligned cameras)."""
    a, d = PlanarPose(1.8, 0.05, math.pi + math.radians(4.0)), desired_pose()
    truth = inverse_displacements(CAM, a, d)
    res = grid_search(exact_splines(SCENE, a), exact_splines(SCENE, d), PP, resolution=0.5,
                      focal=CAM.fu, options=EstimatorOptions(kappa_sign=0))
    assert res.success and res.kappa < 0
    assert estimate_error(res, truth) <= 0.5


def test_grid_bad_input():
    a, d = circular_pose(math.radians(-30), 1.3), desired_pose()
    pa = [c.sample(100) for c in SCENE.apparent_contours(a)]
    pd = [c.sample(100) for c in SCENE.apparent_contours(d)]
    bad = pa[0].copy()
    bad[3] = np.nan
    with pytest.raises(EstimationError, match="NaN"):
        grid_search([bad, pa[1]], pd, PP)
    with pytest.raises(EstimationError, match="resolution"):
        grid_search(pa, pd, PP, resolution=0.0)
    with pytest.raises(EstimationError, match="at most"):
        grid_search(pa, pd, PP, resolution=1e-3)
    with pytest.raises(EstimationError, match="different numbers"):
        grid_search(pa, pd[:1], PP)
    with pytest.raises(EstimationError, match="under-determined"):
        grid_search(pa[:1], pd[:1], PP)
    with pytest.raises(EstimationError, match="focal"):
        grid_search(pa, pd, PP, calibrated=True)
    res = grid_search(pa[::-1], pd, PP, resolution=1.0,
                      options=EstimatorOptions(grid_max_objective=1e-4))
    assert not res.success and "do not satisfy" in res.reason
