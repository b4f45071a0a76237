"""epiopt.estimation.uncertainty: the first-order statistics of an estimate.

References (none computed by the code under test):
* a Monte Carlo spread: exact conic contours with seeded Gaussian noise on the points,
  fitted and estimated many times; the spread of the estimates is the reference for the
  reported standard deviation;
* the chi-square law: at the truth the weighted residuals are standard normal, so
  ``chi2`` stays below high quantiles of a chi-square law with ``dof`` degrees of freedom;
* the exact epipoles of :func:`epiopt.geometry.inverse_displacements`.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from factories import desired_pose, paper_camera
from scipy.stats import chi2

from epiopt.contours import fit_closed_bspline
from epiopt.estimation import EpipoleEstimator, EstimatorOptions
from epiopt.estimation.uncertainty import contour_noise
from epiopt.geometry import baseline_angle, circular_pose, inverse_displacements
from epiopt.scene import Ellipsoid, Scene

CAM = paper_camera()
PP = CAM.principal_point
SCENE = Scene(CAM, (
    Ellipsoid([-0.65, 0.55, -0.35], [0.15, 0.07, 0.08], yaw=math.radians(-40)),
    Ellipsoid([-0.8, 0.2, -0.25], [0.06, 0.12, 0.07], yaw=math.radians(25)),
))


def noisy_splines(pose, sigma, rng, n=300, n_ctrl=16):
    out = []
    for c in SCENE.apparent_contours(pose):
        p = c.sample(n)
        out.append(fit_closed_bspline(p + rng.normal(0.0, sigma, p.shape), n_ctrl=n_ctrl))
    return out


def test_contour_noise_is_a_multiple_of_the_fit_residual_with_a_floor():
    rng = np.random.default_rng(0)
    c = SCENE.apparent_contours(circular_pose(math.radians(-30), 1.2))[0]
    p = c.sample(300)
    sp = fit_closed_bspline(p + rng.normal(0.0, 0.2, p.shape), n_ctrl=16)
    assert sp.rms_residual == pytest.approx(0.2 * math.sqrt(2) * math.sqrt(1 - 32 / 600),
                                            rel=0.15)  # 2-D residual of 0.2 px per axis
    assert contour_noise(sp, floor_px=1e-4, factor=0.7) == pytest.approx(0.7 * sp.rms_residual)
    assert contour_noise(sp, floor_px=5.0, factor=0.7) == 5.0
    exact = fit_closed_bspline(p, n_ctrl=48)
    assert contour_noise(exact, floor_px=1e-4, factor=0.7) == pytest.approx(1e-4)


@pytest.mark.parametrize("calibrated", [False, True])
def test_reported_std_matches_the_monte_carlo_spread(calibrated):
    """Independent point noise: the first-order std against the spread over 40 draws.

    The noise model's factor is 1 for independent noise on the points
    (``noise_factor`` calibrates correlated image noise; here it is set so that the model
    is the true one: sigma_curve ~ rms sqrt(n_ctrl / m) for a least-squares fit).
    """
    a, d = circular_pose(math.radians(-35), 1.25), desired_pose()
    truth = inverse_displacements(CAM, a, d)
    sigma, m, n_ctrl = 0.05, 300, 16
    factor = math.sqrt(n_ctrl / (m - n_ctrl)) / math.sqrt(2)  # 2-D residual -> normal noise
    est = EpipoleEstimator(2, calibrated=calibrated,
                           options=EstimatorOptions(noise_factor=factor, max_std_deg=90.0,
                                                    accept_ambiguous=True))
    rng = np.random.default_rng(7)
    ang_a, ang_d, stds, chis = [], [], [], []
    for _ in range(40):
        res = est.solve(noisy_splines(a, sigma, rng, m, n_ctrl),
                        noisy_splines(d, sigma, rng, m, n_ctrl), PP,
                        focal=CAM.fu if calibrated else None)
        assert res.success, res.reason
        ang_a.append(baseline_angle(res.rho_a, CAM.fu))
        ang_d.append(baseline_angle(res.rho_d, CAM.fu))
        stds.append(res.std_deg)
        chis.append(res.chi2)
    spread = np.std(ang_a, ddof=1), np.std(ang_d, ddof=1)
    reported = np.median(np.array(stds), axis=0)
    # a 40-draw spread is known to about +-25 %: the reported std within a factor 1.6
    for s, r in zip(spread, reported, strict=True):
        assert s / 1.6 < r < s * 1.6, (spread, reported)
    # unbiased: the mean is within 3 standard errors of the truth
    assert abs(np.mean(ang_a) - baseline_angle(truth[0], CAM.fu)) < 3 * spread[0] / math.sqrt(40)
    # chi2 is of the order of its degrees of freedom (2K - p): the mean leverage
    # sqrt(n_ctrl / m) of the fit is a first-order model of the curve's error at a
    # tangency point (within a factor 2 in variance), and no draw is an outlier
    dof = 4 - (2 if calibrated else 3)
    assert 0.3 * dof < np.mean(chis) < 4.0 * dof
    assert max(chis) < 4.0 * chi2.ppf(0.999, dof)


def test_exact_contours_have_tiny_chi2_and_std():
    a, d = circular_pose(math.radians(-35), 1.25), desired_pose()
    truth = inverse_displacements(CAM, a, d)
    sa = [fit_closed_bspline(c.sample(400), n_ctrl=48) for c in SCENE.apparent_contours(a)]
    sd = [fit_closed_bspline(c.sample(400), n_ctrl=48) for c in SCENE.apparent_contours(d)]
    res = EpipoleEstimator(2).solve(sa, sd, PP)
    assert res.success and res.dof == 1 and res.chi2 < chi2.ppf(0.99, 1)
    assert max(res.std_deg) < 0.05
    err = abs(baseline_angle(res.rho_a, CAM.fu) - baseline_angle(truth[0], CAM.fu))
    assert err < 5 * res.std_deg[0] + 1e-4


def test_chi2_quantile_is_scipys():
    from scipy.stats import chi2

    from epiopt.estimation.uncertainty import chi2_quantile

    for level in (0.5, 0.99, 0.9999, 1.0 - 1e-9):
        for dof in (1, 2, 3, 7, 40):
            assert chi2_quantile(level, dof) == pytest.approx(chi2.ppf(level, dof), rel=1e-12)
