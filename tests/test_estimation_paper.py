"""The paper's forms, Eq. (9) and Eq. (11) (epiopt.estimation.paper), against the truth.

References: exact epipoles of :func:`epiopt.geometry.inverse_displacements`, and the
default form's estimate (a second method) for the label scale.
"""

from __future__ import annotations

import math

import pytest
from factories import desired_pose, estimate_error, estimation_scene, exact_splines, paper_camera

from epiopt.estimation import EpipoleEstimator
from epiopt.geometry import circular_pose, inverse_displacements

CAM = paper_camera()
PP = CAM.principal_point
SCENE = estimation_scene()


def test_paper_forms_recover_the_same_epipoles_away_from_the_goal(general_estimator):
    d = desired_pose()
    a = circular_pose(math.radians(-30))
    truth = inverse_displacements(CAM, a, d)
    sa, sd = exact_splines(SCENE, a), exact_splines(SCENE, d)
    eq9 = EpipoleEstimator(2, method="paper", symmetric=True).solve(sa, sd, PP)
    assert eq9.success and eq9.method == "paper" and estimate_error(eq9, truth) < 0.01
    a = circular_pose(math.radians(-30), 1.3)
    truth = inverse_displacements(CAM, a, d)
    sa, sd = exact_splines(SCENE, a), exact_splines(SCENE, d)
    eq11 = EpipoleEstimator(2, method="paper").solve(sa, sd, PP)
    default = general_estimator.solve(sa, sd, PP)
    assert eq11.success and estimate_error(eq11, truth) < 0.01
    assert estimate_error(eq11, (default.rho_a, default.rho_d)) < 0.01
    assert eq11.kappa == pytest.approx(default.kappa, rel=1e-3)
