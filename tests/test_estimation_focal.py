"""The focal-length profile test of uncalibrated minima (epiopt.estimation.focal).

References: hand-built minima whose implied focal lengths are known by construction
(``kappa^2 = (1 + f^2 rho_a^2) / (1 + f^2 rho_d^2)``), stand-in calibrated fits with known
answers, and one configuration of the trust benchmark's circle set whose true epipoles
come from the poses (the one where a focal-length prior used to discard the minimum
nearest to the truth and report the other, 83 deg off, as confident).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from epiopt import trust
from epiopt.estimation import EpipoleEstimator, Prior
from epiopt.estimation.focal import focal_lengths_to_test, profile_focal
from epiopt.estimation.result import Minimum
from epiopt.estimation.selection import choose
from epiopt.geometry import inverse_displacements

L = 400.0


def minimum(ra: float, rd: float, f: float | None, chi2: float, *, kappa: float = 1.5,
            focal_std: float = math.nan) -> Minimum:
    """A minimum implying focal length ``f`` (None: the given ``kappa``)."""
    if f is not None:
        kappa = math.sqrt((1 + f * f * ra * ra) / (1 + f * f * rd * rd))
    m = Minimum(ra, rd, kappa, 1e-10)
    m.psi_deg = (math.degrees(math.atan2(1, L * ra)), math.degrees(math.atan2(1, L * rd)))
    m.chi2, m.dof, m.focal_std = chi2, 1, focal_std
    return m


def test_which_focal_lengths_are_tested():
    inside, outside = minimum(0.004, 0.002, 400.0, 1.0), minimum(0.003, 0.001, 250.0, 1.0)
    imaginary = minimum(0.001, 0.002, None, 1.0)
    assert inside.focal_implied == pytest.approx(400.0)
    assert outside.focal_implied == pytest.approx(250.0)
    assert imaginary.focal_implied < 0
    prior = Prior(focal_range=(320.0, 480.0))
    assert focal_lengths_to_test(inside, [inside], prior) == []
    assert focal_lengths_to_test(outside, [outside], prior) == [320.0]
    high = minimum(0.003, 0.001, 600.0, 1.0)
    assert focal_lengths_to_test(high, [high], prior) == [480.0]
    # two first-order standard deviations reach the range: no test
    near = minimum(0.003, 0.001, 300.0, 1.0, focal_std=11.0)
    assert focal_lengths_to_test(near, [near], prior) == []
    lo, hi = prior.focal_range
    assert focal_lengths_to_test(imaginary, [imaginary], prior) == pytest.approx(
        [lo, math.sqrt(lo * hi), hi])
    # without a prior: an imaginary minimum at the focal lengths the others imply
    assert focal_lengths_to_test(imaginary, [imaginary, inside, outside], None) == \
        pytest.approx([250.0, 400.0])
    assert focal_lengths_to_test(outside, [outside, inside], None) == []


def test_profile_keeps_only_fits_in_the_minimums_own_valley():
    out = minimum(0.003, 0.001, 250.0, 1.0)
    other = minimum(0.02, 0.01, 400.0, 0.5)
    calls = []

    def fit(ra, rd, f):
        calls.append((ra, rd, f))
        # one fit slid to the other minimum (ignored), one stayed near its own
        return [(other.psi_deg, 0.6), ((out.psi_deg[0] + 1.0, out.psi_deg[1] - 1.0), 2.5)]

    profile_focal([out, other], Prior(focal_range=(320.0, 480.0)), fit)
    assert calls == [(out.rho_a, out.rho_d, 320.0)]       # only the one outside is tested
    assert out.focal_profile == (320.0, 2.5)
    assert all(math.isnan(v) for v in other.focal_profile)

    def slides(ra, rd, f):
        return [(other.psi_deg, 0.6)]

    lone = minimum(0.003, 0.001, 250.0, 1.0)
    profile_focal([lone, other], Prior(focal_range=(320.0, 480.0)), slides)
    assert all(math.isnan(v) for v in lone.focal_profile)


@pytest.mark.parametrize("profile_chi2, kept", [(3.0, True), (40.0, False)])
def test_choose_keeps_a_minimum_whose_calibrated_fit_in_range_is_not_significantly_worse(
        profile_chi2, kept):
    kw = dict(ambiguity_factor=10.0, floor=1e-12, max_objective=1e-4, level=0.99, margin=1.0)
    wrong = minimum(0.02, 0.01, 400.0, 0.01)
    right = minimum(0.003, 0.001, 250.0, 1.0)
    right.focal_profile = (320.0, profile_chi2)             # limit: 1.0 + 6.63
    c = choose([wrong, right], Prior(focal_range=(320.0, 480.0)), L, **kw)
    assert c.minimum is wrong
    assert c.ambiguous is kept
    assert (id(right) in c.rejected) is not kept
    # the same for an imaginary focal length, with or without a prior
    imag = minimum(0.001, 0.002, None, 1.0)
    imag.focal_profile = (400.0, profile_chi2)
    c = choose([wrong, imag], None, L, **kw)
    assert c.ambiguous is kept
    # no chi-square level (the grid search): the implied value alone decides
    c = choose([wrong, right], Prior(focal_range=(320.0, 480.0)), L,
               **{**kw, "level": None})
    assert not c.ambiguous and id(right) in c.rejected


def test_a_focal_prior_no_longer_hides_the_minimum_near_the_truth():
    """Circle set, configuration 162 (theta 16.8 deg, rendered images): the minimum
    nearest to the truth implies about 300 px (the truth is 400) with a first-order
    std of 2 px, and fits at 320 px within chi2 2; the other minimum is 80 deg off."""
    c, _ = trust.draw_item({"set": "circle", "part": "random", "index": 162})
    cam = c.scene.camera
    truth = inverse_displacements(cam, c.actual, c.desired)
    views = trust.two_view_contours(c.scene, c.actual, c.desired, "image",
                                    order="scene").fit()
    est = EpipoleEstimator(len(c.scene.objects))
    prior = Prior(focal_range=(0.8 * cam.fu, 1.2 * cam.fu))
    res = est.solve(views.splines_a, views.splines_d, cam.principal_point, prior=prior)

    def err_deg(m):  # the larger angle between estimated and true baselines (true fu)
        return max(abs(math.degrees(math.atan2(1, cam.fu * r) - math.atan2(1, cam.fu * t)))
                   for r, t in ((m.rho_a, truth[0]), (m.rho_d, truth[1])))

    assert not res.success and res.ambiguous
    near = min(res.candidates, key=err_deg)
    assert err_deg(near) < 5.0
    assert near.focal_implied < 0.8 * cam.fu                 # the implied value is wrong
    assert near.focal_profile[0] == pytest.approx(0.8 * cam.fu)
    assert near.focal_profile[1] - near.chi2 < 6.63           # chi2(1) at 0.99
    assert np.isfinite(near.chi2)
