"""Result records of the estimators (epiopt.estimation.result).

References: the camera's focal length, against the label scale of exact conic tangents at
the true epipoles (:func:`epiopt.tangents.conic_tangents`); the closed form of the implied
focal length; hand-built records for the derived fields and the JSON.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from factories import desired_pose, estimation_scene, paper_camera

from epiopt.estimation import EstimationResult
from epiopt.estimation.result import Minimum, implied_focal
from epiopt.geometry import circular_pose, inverse_displacements
from epiopt.tangents import conic_tangents

CAM = paper_camera()
PP = CAM.principal_point
SCENE = estimation_scene()


@pytest.mark.parametrize("phi,r", [(-60, 1.5), (-20, 1.2), (-10, 0.8), (15, 1.6)])
def test_implied_focal_of_the_true_label_scale_is_the_focal_length(phi, r):
    """implied_focal inverts |kappa| = sqrt((1 + fu^2 rho_a^2) / (1 + fu^2 rho_d^2)).

    Reference: the camera's fu; kappa from the labels of exact conic tangents at the true
    epipoles (not from any estimator).
    """
    a, d = circular_pose(math.radians(phi), r), desired_pose()
    ra, rd = inverse_displacements(CAM, a, d)
    ca_, cd_ = SCENE.apparent_contours(a)[0], SCENE.apparent_contours(d)[0]
    kappa = float(np.mean(conic_tangents(cd_.matrix, rd, PP).labels
                          / conic_tangents(ca_.matrix, ra, PP).labels))
    assert implied_focal(ra, rd, kappa) == pytest.approx(CAM.fu, rel=1e-6)
    assert implied_focal(ra, rd, -kappa) == pytest.approx(CAM.fu, rel=1e-6)  # |kappa|


def test_implied_focal_is_nan_when_undetermined_and_negative_when_imaginary():
    assert math.isnan(implied_focal(0.002, -0.002, 1.0))   # symmetric: any fu fits
    assert math.isnan(implied_focal(0.0, 0.0, 1.0))        # both epipoles at infinity
    assert math.isnan(implied_focal(math.nan, 0.0, 1.2))
    # kappa > 1 needs |rho_a| > kappa |rho_d|: the reverse has no real focal length
    f = implied_focal(0.001, 0.002, 1.5)
    assert f < 0 and f == pytest.approx(-math.sqrt(1.25 / (4e-6 * 2.25 - 1e-6)))


def test_result_fields_and_json(general_estimator, ellipsoid_views):
    sa, sd = ellipsoid_views
    res = general_estimator.solve(sa, sd, PP)
    out = json.loads(json.dumps(res.to_dict()))
    assert out["success"] is True and out["method"] == "nlp"
    assert out["e_a"][0] == pytest.approx(PP[0] + 1.0 / res.rho_a)
    assert out["e_a"][1] == pytest.approx(PP[1])
    assert len(out["starts"]) == len(res.starts) >= 1
    assert {"x0", "status", "iterations", "objective", "time_s"} <= set(out["starts"][0])
    assert res.tangents["a"].shape == (2, 2) and res.tangents["labels_d"].shape == (2, 2)
    assert res.time_s > 0 and res.n_starts_run >= 1
    # at infinity: no pixel position, infinite displacement, JSON null
    inf = EstimationResult(rho_a=0.0, rho_d=-0.0, kappa=1.0, objective=0.0, success=True)
    assert inf.e_a is None and math.isinf(inf.de_a) and inf.de_d == -math.inf
    assert json.loads(json.dumps(inf.to_dict()))["de_a"] is None


def test_a_failed_result_reports_the_best_rejected_minimum():
    m = Minimum(1e-3, -2e-3, 0.9, 0.5, [0], (10.0, 20.0))
    res = EstimationResult.failed("too large", [m, Minimum(0.0, 0.0, 1.0, 0.7, [1])],
                                  method="grid", scale=400.0)
    assert not res.success and res.reason == "too large" and len(res.minima) == 2
    assert (res.rho_a, res.rho_d, res.kappa, res.objective) == (1e-3, -2e-3, 0.9, 0.5)
    assert res.method == "grid" and res.scale == 400.0
    none = EstimationResult.failed("nothing", [])
    assert not none.success and none.minima == []
    assert all(math.isnan(v) for v in (none.rho_a, none.rho_d, none.kappa, none.objective))
