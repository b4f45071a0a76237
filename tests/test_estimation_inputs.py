"""Input checks and identifiability (epiopt.estimation.inputs).

References: objects whose contours are symmetric about the horizon by construction
(spheres centred at the camera's height), counted by hand; exact epipoles of
:func:`epiopt.geometry.inverse_displacements`; mirror images about the horizon written
here for :func:`~epiopt.estimation.inputs.horizon_asymmetry`.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from factories import (
    desired_pose,
    estimate_error,
    estimation_scene,
    exact_splines,
    min_estimate_error,
    paper_camera,
)

from epiopt.errors import EpioptError, EstimationError
from epiopt.estimation import EpipoleEstimator, inputs
from epiopt.geometry import circular_pose, inverse_displacements
from epiopt.scene import Scene, Sphere

CAM = paper_camera()
PP = CAM.principal_point
SCENE = estimation_scene()


def test_under_determined_requests_are_refused():
    with pytest.raises(EstimationError, match="under-determined"):
        EpipoleEstimator(1)
    with pytest.raises(EstimationError, match="focal length"):
        EpipoleEstimator(2, method="paper", calibrated=True)
    EpipoleEstimator(1, calibrated=True)  # square, allowed (ambiguity is reported)
    EpipoleEstimator(1, symmetric=True)

    # spheres centred at the camera's height: contours symmetric about the horizon
    level = Scene(CAM, (Sphere([-0.7, 0.45, 0.0], 0.08), Sphere([-0.8, 0.15, 0.0], 0.08)))
    a, d = circular_pose(math.radians(-30)), desired_pose()
    sa, sd = exact_splines(level, a), exact_splines(level, d)
    with pytest.raises(EstimationError, match="symmetric about the horizon"):
        EpipoleEstimator(2).solve(sa, sd, PP)
    with pytest.raises(EstimationError, match="symmetric about the horizon"):
        EpipoleEstimator(1, calibrated=True).solve(sa[:1], sd[:1], PP, focal=CAM.fu)
    res = EpipoleEstimator(1, symmetric=True).solve(sa[:1], sd[:1], PP)  # one equation left
    # square: here a second exact root exists, reported as ambiguity (not a usable estimate)
    assert res.ambiguous and not res.success
    assert min_estimate_error(res, inverse_displacements(CAM, a, d)) < 0.01


def test_malformed_input_raises_clear_errors(general_estimator, ellipsoid_views):
    sa, sd = ellipsoid_views
    pts = sa[0].sample(100)
    nan = pts.copy()
    nan[5, 1] = np.nan
    cases = [
        (([nan, sa[1]], sd, PP), {}, "NaN"),
        (([np.empty((0, 2)), sa[1]], sd, PP), {}, "empty"),
        (([], sd, PP), {}, "no contours"),
        ((sa, sd[:1], PP), {}, "different numbers"),
        ((sa, sd, (np.nan, 120.0)), {}, "principal_point"),
        ((sa, sd, PP), {"image_shapes": ((240, 320), (480, 640))}, "different sizes"),
        ((sa, sd, PP), {"prior": "previous"}, "Prior"),
    ]
    for args, kw, match in cases:
        with pytest.raises(EstimationError, match=match):
            general_estimator.solve(*args, **kw)
    with pytest.raises(EstimationError, match="built for 2 object"):
        EpipoleEstimator(2).solve(sa + sa[:1], sd + sd[:1], PP)
    with pytest.raises(EstimationError, match="focal"):
        EpipoleEstimator(2, calibrated=True).solve(sa, sd, PP)
    with pytest.raises(EstimationError, match="method"):
        EpipoleEstimator(2, method="simplex")
    # every error is an EpioptError (a ValueError), never a CasADi RuntimeError
    assert issubclass(EstimationError, EpioptError) and issubclass(EstimationError, ValueError)


def test_point_contours_are_fitted(general_estimator, ellipsoid_views):
    """Point arrays are fitted with the package's default rule (0.02 px RMS target).

    The tolerance is loose on purpose: with two objects a 0.02 px contour error moves
    the epipoles by tenths of a degree (the estimate's sensitivity, not an error here).
    """
    sa, sd = ellipsoid_views
    res = general_estimator.solve([s.sample(300) for s in sa], [s.sample(300) for s in sd], PP)
    ref = general_estimator.solve(sa, sd, PP)
    assert res.success
    assert estimate_error(res, (ref.rho_a, ref.rho_d)) < 1.0


# ---------------------------------------------------------------- hand-made contours
def ellipse(cu, cv, a, b, n=720):
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return np.c_[cu + a * np.cos(t), cv + b * np.sin(t)]


def test_horizon_asymmetry_is_zero_for_a_mirror_symmetric_contour_only():
    v0 = 120.0
    assert inputs.horizon_asymmetry(ellipse(60.0, v0, 20.0, 12.0), v0) < 1e-4
    # shifted by 3 px: the mirror image of the top misses the bottom by 6 px; size is
    # the box diagonal hypot(40, 24)
    shifted = inputs.horizon_asymmetry(ellipse(60.0, v0 + 3.0, 20.0, 12.0), v0)
    assert shifted == pytest.approx(6.0 / math.hypot(40.0, 24.0), rel=1e-3)
    # an egg symmetric about its own axis only when that axis is the horizon
    t = np.linspace(0.0, 2 * np.pi, 720, endpoint=False)
    egg = np.c_[60 + 20 * np.cos(t) * (1 + 0.3 * np.cos(t)), v0 + 12 * np.sin(t)]
    assert inputs.horizon_asymmetry(egg, v0) < 1e-3
    upright = np.c_[60 + 12 * np.sin(t), v0 + 20 * np.cos(t) * (1 + 0.3 * np.cos(t))]
    # its axis vertical: it reaches 26 px from the horizon on one side, 14 px on the other
    assert inputs.horizon_asymmetry(upright, v0) == pytest.approx(
        12.0 / math.hypot(24.0, 40.0), rel=1e-3)


def test_count_equations_counts_one_per_horizon_symmetric_object():
    v0 = 120.0
    level, low = ellipse(60.0, v0, 20.0, 12.0), ellipse(200.0, v0 + 40.0, 15.0, 10.0)
    assert inputs.count_equations([level, low], [level, low], v0, 0.01) == (3, [0])
    # symmetric in one view only: two equations
    assert inputs.count_equations([level], [low], v0, 0.01) == (2, [])
    with pytest.raises(EstimationError, match=r"under-determined: 1 object\(s\) give 1 "):
        inputs.check_identifiable([level], [level], v0, "calibrated", 0.01)
    assert inputs.check_identifiable([level], [level], v0, "symmetric", 0.01) == (1, [0])


def test_the_scalar_checks():
    assert inputs.variant_name(True, True) == "symmetric"
    assert inputs.variant_name(True, False) == "calibrated"
    assert inputs.variant_name(False, False) == "general"
    assert inputs.check_principal_point(np.array([160, 120])) == (160.0, 120.0)
    assert inputs.check_focal(None, required=False) is None
    assert inputs.check_focal("400", required=True) == 400.0
    for bad in (0.0, -1.0, math.inf, "wide"):
        with pytest.raises(EstimationError, match="focal"):
            inputs.check_focal(bad, required=True)
    for bad in (True, 2.5, 0, "2"):
        with pytest.raises(EstimationError, match="n_objects"):
            inputs.check_n_objects(bad, "general")
    assert inputs.check_n_objects(np.int64(2), "general") == 2
    inputs.check_image_shapes(((240, 320), (240, 320, 3)))  # colour and grey: same size
    with pytest.raises(EstimationError, match="pair of image shapes"):
        inputs.check_image_shapes((240, 320))
