"""Tests of epiopt.estimation.views: the two views of a solve prepared once.

References: the contours' own evaluation (:meth:`ClosedBSpline.sample`), the scaled
coordinates' definition ``(p - pp) / L``, and contours moved by a known number of pixels
(the identical-views test must refuse exactly the ones within its noise limit).
"""

from __future__ import annotations

import numpy as np
import pytest
from factories import desired_pose, estimation_scene, exact_splines, paper_camera

from epiopt.contours import ClosedBSpline
from epiopt.errors import EstimationError
from epiopt.estimation import EstimatorOptions
from epiopt.estimation.views import identical_views, prepare_views

CAM = paper_camera()
PP = CAM.principal_point


def _prepare(sa, sd, **kw):
    return prepare_views(sa, sd, PP, CAM.fu, None, n_objects=len(sa), variant="general",
                         calibrated=False, options=EstimatorOptions(**kw))


def test_the_prepared_views_are_the_samples_in_scaled_coordinates():
    sa = exact_splines(estimation_scene(), desired_pose())
    d = _prepare(sa, sa, n_samples=40)
    assert d.L == CAM.fu and d.phi == 1.0 and d.pp == tuple(PP)
    for sp, pix, poly in zip(sa, d.samples_a, d.polys_a, strict=True):
        ref = sp.evaluate(np.arange(40) / 40)
        np.testing.assert_allclose(pix, ref, atol=1e-12)
        np.testing.assert_allclose(poly, (ref - np.asarray(PP)) / CAM.fu, atol=1e-14)
    assert d.cs.K == len(sa) and len(d.noise_a) == len(d.noise_d) == len(sa)
    with pytest.raises(EstimationError):
        _prepare(sa, sa[:1])


def test_views_are_identical_within_their_noise_limit_only():
    sa = exact_splines(estimation_scene(), desired_pose())
    # 3 noise standard deviations of 1e-4 px in both views: a limit of 4.2e-4 px
    for shift, same in ((0.0, True), (3e-4, True), (1e-3, False), (5.0, False)):
        moved = [ClosedBSpline(s.ctrl + [shift, 0.0]) for s in sa]
        why = identical_views(_prepare(sa, moved), 3.0)
        assert bool(why) is same, (shift, why)
        if same:
            assert "identical within the contour noise" in why
