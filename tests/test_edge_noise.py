"""The extractor's error as the contour noise floor of image splines.

References: the exact apparent contours (conics) of the rendered scenes, against which
the fitted splines' error is measured independently of the constant; a mirror-symmetric
configuration of the trust benchmark whose true epipoles come from the poses.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from epiopt import trust
from epiopt.contours import ClosedBSpline, fit_closed_bspline
from epiopt.errors import ContourError
from epiopt.estimation import EpipoleEstimator
from epiopt.estimation.uncertainty import contour_noise
from epiopt.geometry import PlanarPose, inverse_displacements
from epiopt.imaging import EDGE_NOISE_PX
from epiopt.pipeline import ReferenceContours, extraction_errors, two_view_contours
from epiopt.scene import default_scene


def circle(n=200, r=20.0):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.c_[160 + r * np.cos(t), 120 + r * np.sin(t)]


def test_the_spline_floor_bounds_the_noise_from_below():
    s = fit_closed_bspline(circle(), noise_floor_px=0.01)
    assert s.noise_floor_px == 0.01 and 0.7 * s.rms_residual < 0.01
    assert contour_noise(s, floor_px=1e-4, factor=0.7) == pytest.approx(0.01)
    assert contour_noise(s, floor_px=0.02, factor=0.7) == pytest.approx(0.02)
    plain = fit_closed_bspline(circle())
    assert plain.noise_floor_px is None
    assert contour_noise(plain, floor_px=1e-4, factor=0.7) == pytest.approx(
        max(1e-4, 0.7 * plain.rms_residual))
    noisy = fit_closed_bspline(circle() + np.random.default_rng(0).normal(0, 0.1, (200, 2)),
                               noise_floor_px=0.01)
    assert contour_noise(noisy, floor_px=1e-4, factor=0.7) == pytest.approx(
        0.7 * noisy.rms_residual)                            # the residual, when larger
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(ContourError, match="noise_floor_px"):
            ClosedBSpline(plain.ctrl, noise_floor_px=bad)


def test_image_pipelines_put_the_extractors_error_on_their_splines():
    scene = default_scene()
    a, d = PlanarPose(0.93969, -0.34202, math.radians(160)), PlanarPose(1.0, 0.0, math.pi)
    img = two_view_contours(scene, a, d, "image").fit()
    exact = two_view_contours(scene, a, d, "exact").fit()
    assert all(s.noise_floor_px == EDGE_NOISE_PX for s in [*img.splines_a, *img.splines_d])
    assert all(s.noise_floor_px is None for s in [*exact.splines_a, *exact.splines_d])
    ref = ReferenceContours(scene, d, source="image")
    assert all(s.noise_floor_px == EDGE_NOISE_PX for s in ref.splines_d)
    assert all(s.noise_floor_px == EDGE_NOISE_PX
               for s in ref.fit(ref.points(a), None, "actual"))
    assert all(s.noise_floor_px is None
               for s in ReferenceContours(scene, d, source="exact").splines_d)


def test_the_constant_is_the_fitted_curves_error_against_the_exact_conics():
    """Measured here on other poses than the benchmark's: the RMS distance of the fitted
    splines of noise-free renders to the exact conics is of the constant's size, and
    larger than what their fit residuals (times the noise factor) would say."""
    scene = default_scene()
    poses = [PlanarPose(1.2, -0.5, math.radians(165)), PlanarPose(0.9, 0.2, math.radians(185))]
    err = extraction_errors(scene, poses)
    assert not err["failures"]
    assert 0.5 * EDGE_NOISE_PX < err["spline_rms"] < 2.0 * EDGE_NOISE_PX
    views = two_view_contours(scene, *poses, "image").fit()
    residual = [0.7 * s.rms_residual for s in [*views.splines_a, *views.splines_d]]
    assert min(residual) < err["spline_rms"]


def test_a_mirror_scene_is_ambiguous_not_confidently_wrong_on_rendered_images():
    """Mirror set, configuration 81 (calibrated): with the fit residual alone as the
    noise (0.0014 px on the small sphere, whose curve is 0.012 px off), the mirror
    solution's chi2 was 14 and the truth's 103, and the estimate was confident and
    72 deg off."""
    c, _ = trust.draw_item({"set": "mirror", "part": "random", "index": 81})
    cam = c.scene.camera
    truth = inverse_displacements(cam, c.actual, c.desired)
    views = two_view_contours(c.scene, c.actual, c.desired, "image", order="scene").fit()
    res = EpipoleEstimator(len(c.scene.objects), calibrated=True).solve(
        views.splines_a, views.splines_d, cam.principal_point, focal=cam.fu)
    assert not res.success and res.ambiguous

    def err_deg(m):
        return max(abs(math.degrees(math.atan2(1, cam.fu * r) - math.atan2(1, cam.fu * t)))
                   for r, t in ((m.rho_a, truth[0]), (m.rho_d, truth[1])))

    assert min(err_deg(m) for m in res.candidates) < 0.5
    assert min(min(n) for n in res.noise_px) >= EDGE_NOISE_PX
