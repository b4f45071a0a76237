"""The first-order error model (epiopt.estimation.sensitivity) against references made here.

Reference labels: the outer epipolar tangents of an ellipse from the horizon point
``e = (u0 + 1 / rho, v0)`` are the lines through ``e`` with the extreme intercepts
``eta = v / (1 - rho u)`` (centred pixels) over the ellipse, found from its centre, axes and
angle by dense sampling and a bounded scalar search, without epiopt.tangents. The
Jacobian is then a central difference of the residuals ``eta_d - kappa eta_a``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from factories import paper_camera
from scipy.optimize import minimize_scalar

from epiopt.configurations import make_configurations
from epiopt.estimation.sensitivity import (
    first_order_error,
    label_jacobian,
    label_sensitivity,
)
from epiopt.geometry import inverse_displacements
from epiopt.pipeline import exact_points, fit_splines


def _extreme_labels(conic, rho: float, pp) -> np.ndarray:
    """(min, max) intercept of the lines from e to the ellipse, centred pixels."""
    c, (a, b), ang = conic.center, conic.semi_axes, conic.angle
    ax1, ax2 = np.array([math.cos(ang), math.sin(ang)]), np.array([-math.sin(ang), math.cos(ang)])

    def eta(t):
        x = c + a * np.cos(t)[..., None] * ax1 + b * np.sin(t)[..., None] * ax2
        u, v = x[..., 0] - pp[0], x[..., 1] - pp[1]
        return v / (1.0 - rho * u)

    t = np.linspace(0.0, 2 * math.pi, 4001)[:-1]
    out = []
    for sign in (1.0, -1.0):
        k = int(np.argmin(sign * eta(t)))
        r = minimize_scalar(lambda s, sign=sign: sign * float(eta(np.array(s))),
                            bounds=(t[k] - 0.01, t[k] + 0.01), method="bounded",
                            options={"xatol": 1e-13})
        out.append(float(eta(np.array(r.x))))
    return np.array(out)


def _labels(conics, psi, fu, pp, like) -> np.ndarray:
    """Reference labels at direction psi, each pair in the order of ``like`` (package order)."""
    rho = 1.0 / (fu * math.tan(psi))
    out = []
    for k, conic in enumerate(conics):
        lo, hi = _extreme_labels(conic, rho, pp)
        out += [lo, hi] if like[2 * k] < like[2 * k + 1] else [hi, lo]
    return np.array(out)


@pytest.fixture(scope="module")
def configs():
    return make_configurations(3, seed=21, camera=paper_camera(), placement="centre")[0]


def _residual(x, c, calibrated, like_a, like_d):
    """``eta_d - kappa eta_a`` (reference labels) at ``x = (psi_a, psi_d[, kappa])``."""
    cam = c.scene.camera
    ca, cd = c.scene.apparent_contours(c.actual), c.scene.apparent_contours(c.desired)
    k = math.sin(x[1]) / math.sin(x[0]) if calibrated else x[2]
    return (_labels(cd, x[1], cam.fu, cam.principal_point, like_d)
            - k * _labels(ca, x[0], cam.fu, cam.principal_point, like_a))


@pytest.mark.parametrize("calibrated", [False, True], ids=["general", "calibrated"])
def test_jacobian_matches_an_independent_finite_difference(configs, calibrated):
    for c in configs:
        cam = c.scene.camera
        fu, pp = cam.fu, cam.principal_point
        jac = label_jacobian(c.scene, c.actual, c.desired, calibrated=calibrated)
        ra, rd = inverse_displacements(cam, c.actual, c.desired)
        psi_a, psi_d = math.atan2(1.0, fu * ra), math.atan2(1.0, fu * rd)
        la = _labels(c.scene.apparent_contours(c.actual), psi_a, fu, pp, jac.labels_a)
        ld = _labels(c.scene.apparent_contours(c.desired), psi_d, fu, pp, jac.labels_d)
        np.testing.assert_allclose(jac.labels_a, la, atol=1e-8)
        np.testing.assert_allclose(jac.labels_d, ld, atol=1e-8)
        # at the truth the labels are proportional, with the calibrated kappa of Sec. 5
        kappa = math.sqrt((1 + (fu * ra) ** 2) / (1 + (fu * rd) ** 2))
        assert jac.kappa == pytest.approx(kappa, rel=1e-7)
        np.testing.assert_allclose(ld, kappa * la, atol=1e-6 * np.max(np.abs(ld)))
        x0 = np.array([psi_a, psi_d] if calibrated else [psi_a, psi_d, kappa])
        h = 1e-5
        args = (c, calibrated, jac.labels_a, jac.labels_d)
        fd = np.column_stack([(_residual(x0 + h * e, *args) - _residual(x0 - h * e, *args))
                              / (2 * h) for e in np.eye(len(x0))])
        assert jac.matrix.shape == fd.shape
        np.testing.assert_allclose(jac.matrix, fd, rtol=1e-4, atol=1e-4 * np.max(np.abs(fd)))
        # the sensitivity is the norm of the direction rows of the pseudo-inverse
        want = math.degrees(np.linalg.norm(np.linalg.pinv(fd)[:2], 2))
        assert label_sensitivity(jac) == pytest.approx(want, rel=1e-3)


def test_first_order_error_of_exact_contours_is_zero_and_grows_with_the_label_error(configs):
    for c in configs:
        jac = label_jacobian(c.scene, c.actual, c.desired)
        sa = fit_splines(exact_points(c.scene, c.actual, 2048), n_ctrl=64)
        sd = fit_splines(exact_points(c.scene, c.desired, 2048), n_ctrl=64)
        exact = first_order_error(jac, sa, sd)
        assert 0.0 <= exact < 1e-3  # deg: the fit residual only
        # contours grown about their centres by 0.2 px: a label error, a first-order error
        errs = []
        for grow in (0.2, 0.4):
            big = []
            for sp, conic in zip(sd, c.scene.apparent_contours(c.desired), strict=True):
                p = sp.sample(2048)
                r = p - conic.center
                big.append(conic.center + r * (1.0 + grow / np.linalg.norm(r, axis=1))[:, None])
            errs.append(first_order_error(jac, sa, fit_splines(big, n_ctrl=64)))
        assert errs[0] > 100 * exact
        assert errs[1] == pytest.approx(2 * errs[0], rel=0.05)  # linear in the label error


def test_first_order_error_is_nan_when_a_tangent_cannot_be_computed(configs):
    c = configs[0]
    jac = label_jacobian(c.scene, c.actual, c.desired)
    sa = fit_splines(exact_points(c.scene, c.actual, 256), n_ctrl=32)
    sd = fit_splines(exact_points(c.scene, c.desired, 256), n_ctrl=32)
    # an epipole inside the first contour: no tangent
    u = sa[0].centroid()[0] - c.scene.camera.u0
    moved = type(jac)(jac.matrix, jac.labels_a, jac.labels_d, jac.kappa, (1.0 / u, jac.rho[1]),
                      jac.principal_point, jac.calibrated)
    sa_on = [type(sa[0])(sa[0].ctrl - [0.0, sa[0].centroid()[1] - c.scene.camera.v0])] + sa[1:]
    assert math.isnan(first_order_error(moved, sa_on, sd))
