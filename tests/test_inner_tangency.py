"""Inner epipolar tangencies of non-convex contours (EstimatorOptions.inner_tangencies).

The reference is exact: the apparent contours of a peanut-shaped solid of revolution,
whose contour generator is in closed form. The solid:
``r(x)^2 = q(x) = (a^2 - x^2)(beta + gamma x^2 + delta x^3)`` about a horizontal axis
(a waist for ``gamma a^2 > beta``, smooth poles at ``x = +-a``; ``delta`` makes the two
lobes unequal, so that no mirror plane makes the scene ambiguous). From a centre ``C``
(object frame: ``x`` along the axis, ``z`` up) the point ``(x, r cos th, r sin th)`` is on
the contour generator iff ``rho cos(th - alpha) = h(x) = r - r' (x - C_x)``, ``(rho,
alpha)`` the polar form of ``(C_y, C_z)``. Its image, densely sampled, is searched by
brute force for the extrema of the pencil angle through the true epipole.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from factories import baseline_error_deg, estimation_scene
from scipy import optimize

from epiopt.contours import fit_closed_bspline
from epiopt.estimation import EpipoleEstimator, EstimatorOptions
from epiopt.estimation.charts import t_from_rho
from epiopt.estimation.labels import calibrated_kappa
from epiopt.estimation.tangency import ContourSet, match_inner
from epiopt.estimation.uncertainty import weighted_residuals
from epiopt.geometry import Camera, PlanarPose, inverse_displacements, projection_matrix

CAM = Camera(500.0, 500.0, 320.0, 240.0, 640, 480)
ACTUAL = PlanarPose.from_degrees(0.0, 0.0, 90.0)
DESIRED = PlanarPose.from_degrees(0.5, 0.2, 100.0)


class Peanut:
    """The solid: half-length ``a`` (m), shape ``beta``, ``gamma``, centre, axis yaw."""

    def __init__(self, centre=(0.0, 1.6, -0.3), yaw_deg=0.0, a=0.3, beta=0.04,
                 gamma=5.0, delta=8.0) -> None:
        self.c = np.asarray(centre, float)
        self.a, self.beta, self.gamma, self.delta = a, beta, gamma, delta
        y = math.radians(yaw_deg)
        ex = np.array([math.cos(y), math.sin(y), 0.0])
        ey = np.array([-math.sin(y), math.cos(y), 0.0])
        self.R = np.column_stack([ex, ey, [0.0, 0.0, 1.0]])  # object -> world

    def _h(self, x, cx):
        a, b, g, e = self.a, self.beta, self.gamma, self.delta
        w = b + g * x * x + e * x**3
        q = (a * a - x * x) * w
        dq = -2 * x * w + (a * a - x * x) * (2 * g * x + 3 * e * x * x)
        return (q - 0.5 * dq * (x - cx)) / np.sqrt(q), np.sqrt(q)

    def outline(self, pose: PlanarPose, camera: Camera, n: int = 20000) -> np.ndarray:
        """Image (pixels) of the contour generator from ``pose``, (n, 2), closed order."""
        C = np.array([pose.x, pose.y, 0.0])
        co = self.R.T @ (C - self.c)
        rho, alpha = math.hypot(co[1], co[2]), math.atan2(co[2], co[1])

        def f(x):
            return abs(self._h(x, co[0])[0]) - rho

        eps = 1e-12 * self.a
        x1 = optimize.brentq(f, -self.a + eps, 0.0, xtol=1e-15)
        x2 = optimize.brentq(f, 0.0, self.a - eps, xtol=1e-15)
        tau = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
        x = x1 + (x2 - x1) * (1 - np.cos(tau)) / 2
        h, r = self._h(x, co[0])
        th = alpha + np.sign(np.sin(tau)) * np.arccos(np.clip(h / rho, -1.0, 1.0))
        Xo = np.column_stack([x, r * np.cos(th), r * np.sin(th)])
        Xw = Xo @ self.R.T + self.c
        P = projection_matrix(camera, pose)
        xh = np.column_stack([Xw, np.ones(n)]) @ P.T
        return xh[:, :2] / xh[:, 2:]


def inner_extrema_dense(points: np.ndarray, rho: float, principal_point) -> np.ndarray:
    """Brute force: the points where the angle of the line from the epipole
    ``(u0 + 1/rho, v0)`` has a local extremum along a dense closed polyline, except the
    global two (the outer tangents), (M, 2) pixels."""
    u = points[:, 0] - principal_point[0]
    v = points[:, 1] - principal_point[1]
    # direction of x - e, homogeneous: (u - 1/rho, v) ~ (rho u - 1, rho v)
    phi = np.unwrap(2 * np.arctan2(rho * v, rho * u - 1.0)) / 2
    dphi = np.diff(np.append(phi, phi[0]))
    sgn = np.sign(dphi)
    turn = np.flatnonzero(sgn != np.roll(sgn, 1))
    outer = {int(turn[np.argmax(phi[turn])]), int(turn[np.argmin(phi[turn])])}
    return points[[t for t in turn if int(t) not in outer]]


@pytest.fixture(scope="module")
def views():
    obj = Peanut()
    pts = [obj.outline(p, CAM) for p in (ACTUAL, DESIRED)]
    splines = [fit_closed_bspline(p[::20], n_ctrl=48) for p in pts]
    return pts, splines, inverse_displacements(CAM, ACTUAL, DESIRED)


def _contour_set(splines):
    sa, sd = splines
    return ContourSet([sa], [sd], [sa.sample(96)], [sd.sample(96)], CAM.principal_point,
                      CAM.fu)


def test_inner_tangencies_are_the_brute_force_extrema_and_correspond(views):
    pts, splines, (ra, rd) = views
    cs = _contour_set(splines)
    ta, td = float(t_from_rho(ra, CAM.fu)), float(t_from_rho(rd, CAM.fu))
    kappa = float(calibrated_kappa(ta, td, 1.0))
    objs, s_a, s_d, unmatched = cs.inner_pairs(ta, td, kappa, n_dense=512, min_depth_px=1.0,
                                               match_deg=2.0, newton_steps=6)
    assert objs == (0, 0, 0, 0) and unmatched == 0
    for c, s, P, rho in ((0, s_a, pts[0], ra), (1, s_d, pts[1], rd)):
        ref = inner_extrema_dense(P, rho, CAM.principal_point)
        assert len(ref) == 4
        got = cs.jet(np.full(len(s), c), s, 0)[0] * CAM.fu + np.asarray(CAM.principal_point)
        dist = np.hypot(*(got[:, None] - ref[None]).transpose(2, 0, 1)).min(axis=1)
        assert dist.max() < 0.1, dist          # pixels, on a contour ~190 px across
    # corresponding: the frontier points' labels map by the pencil map of the truth
    w = weighted_residuals(cs, "calibrated", ta, td, kappa, *_outer(cs, ta, td, kappa),
                           sigma_a=[0.01], sigma_d=[0.01], phi=1.0, inner=(objs, s_a, s_d))
    assert np.abs(w[2:]).max() < 3.0, w


def _outer(cs, ta, td, kappa):
    """Outer tangency parameters (K, 2) at the true epipoles, paired (start, end)."""
    out = []
    for c, t in ((0, ta), (1, td)):
        s = np.arange(4096) / 4096
        x = cs.jet(np.full(s.size, c), s, 0)[0]
        phi = np.mod(np.arctan2(x[:, 1], math.cos(t) - math.sin(t) * x[:, 0]), math.pi)
        ps = np.sort(phi)
        gaps = np.append(np.diff(ps), ps[0] + math.pi - ps[-1])
        rel = np.mod(phi - ps[(np.argmax(gaps) + 1) % s.size], math.pi)
        out.append(np.array([[s[np.argmin(rel)], s[np.argmax(rel)]]]))
    if kappa < 0:
        out[1] = out[1][:, ::-1]
    return out


def test_match_inner_uses_order_and_side_then_prediction():
    phi = np.array([0.1, 0.2, 0.3, 0.4])
    side = np.array([-1, 1, -1, 1])
    assert match_inner(phi, side, phi + 0.01, side, 1.0, 0.05) == [(0, 0), (1, 1), (2, 2),
                                                                 (3, 3)]
    # reversed pencil map: order and side reversed
    assert match_inner(phi, side, phi[::-1], -side[::-1], -1.0, 0.05) == [
        (0, 3), (1, 2), (2, 1), (3, 0)]
    # a concavity seen in one view only: the others by their predicted angle
    pd = np.array([0.1, 0.2, 0.25, 0.26, 0.3, 0.4])
    sd = np.array([-1, 1, -1, 1, -1, 1])
    assert match_inner(phi, side, pd, sd, 1.0, 0.02) == [(0, 0), (1, 1), (2, 4), (3, 5)]
    assert match_inner(phi, side, np.empty(0), np.empty(0, int), 1.0, 0.02) == []


def test_the_estimate_uses_the_inner_tangencies(views):
    _, (sa, sd), truth = views
    res = EpipoleEstimator(1, calibrated=True).solve([sa], [sd], CAM.principal_point,
                                                     focal=CAM.fu)
    assert res.success and not res.ambiguous, res.reason
    assert res.n_inner == 4 and res.tangents["inner_a"].shape == (4,)
    err = max(baseline_error_deg(res.rho_a, truth[0], CAM.fu),
              baseline_error_deg(res.rho_d, truth[1], CAM.fu))
    assert err < 0.01
    # the outer tangents alone do not decide (one object: as many equations as unknowns)
    off = EpipoleEstimator(1, calibrated=True, options=EstimatorOptions(
        inner_tangencies=False)).solve([sa], [sd], CAM.principal_point, focal=CAM.fu)
    assert off.n_inner == 0
    assert not off.success


def test_a_warm_start_keeps_the_inner_tangencies(views):
    _, (sa, sd), _ = views
    est = EpipoleEstimator(1, calibrated=True)
    cold = est.solve([sa], [sd], CAM.principal_point, focal=CAM.fu)
    moved = PlanarPose.from_degrees(0.02, 0.01, 90.5)
    sa2 = fit_closed_bspline(Peanut().outline(moved, CAM)[::20], n_ctrl=48)
    warm = est.solve([sa2], [sd], CAM.principal_point, focal=CAM.fu, warm_start=cold)
    truth = inverse_displacements(CAM, moved, DESIRED)
    assert warm.success and warm.warm and warm.n_inner == 4
    assert max(baseline_error_deg(warm.rho_a, truth[0], CAM.fu),
               baseline_error_deg(warm.rho_d, truth[1], CAM.fu)) < 0.01


def test_convex_contours_have_no_inner_tangencies(ellipsoid_views):
    sa, sd = ellipsoid_views
    cam = estimation_scene().camera
    on = EpipoleEstimator(2).solve(sa, sd, cam.principal_point)
    off = EpipoleEstimator(2, options=EstimatorOptions(inner_tangencies=False)).solve(
        sa, sd, cam.principal_point)
    assert on.success and on.n_inner == 0 and on.tangents["inner_a"].size == 0
    assert all(m.n_inner == 0 for m in on.minima)
    assert (on.rho_a, on.rho_d, on.chi2) == (off.rho_a, off.rho_d, off.chi2)


def _minimum(rho_a, n_inner, chi2, dof, chi2_outer):
    from epiopt.estimation.result import Minimum

    return Minimum(rho_a, 0.001, 1.0, 1e-20, [0], (60.0 + 1e4 * rho_a, 80.0), {
        "chi2_outer": chi2_outer}, chi2=chi2, dof=dof, n_inner=n_inner)


def test_a_minimum_that_fits_more_inner_tangencies_rules_out_the_others():
    from epiopt.estimation.selection import choose
    from epiopt.estimation.uncertainty import chi2_quantile

    kw = {"ambiguity_factor": 10.0, "floor": 1e-12, "max_objective": 1e-4, "level": 0.99,
          "margin": 4.0, "inner_level": 0.999, "inner_min_support": 3}
    rich = _minimum(0.001, 3, 2.0, 1, 1e-3)
    poor = _minimum(0.002, 0, 1e-30, 0, 1e-30)
    got = choose([poor, rich], None, 1000.0, **kw)
    assert got.minimum is rich and not got.ambiguous
    assert "fewer inner tangencies" in got.rejected[id(poor)]
    # too few pairs for the rule, or a fit outside the noise: the outer tangents decide,
    # equally well here (ambiguous)
    for n, chi2 in ((2, 2.0), (3, chi2_quantile(0.999, 1) + 1.0)):
        rich = _minimum(0.001, n, chi2, 1, 1e-3)
        got = choose([poor, rich], None, 1000.0, **kw)
        assert got.ambiguous and not got.rejected
    # another minimum that explains nearly as many (within the margin): not decided
    rich, near = _minimum(0.001, 3, 2.0, 1, 1e-3), _minimum(0.003, 2, 1.0, 1, 1e-3)
    got = choose([poor, near, rich], None, 1000.0, **{**kw, "inner_margin": 2})
    assert got.ambiguous and not got.rejected
    got = choose([poor, near, rich], None, 1000.0, **{**kw, "inner_margin": 1})
    assert got.minimum is rich and set(got.rejected) == {id(poor), id(near)}
    # the same evidence (the same number of inner tangencies): the full chi2 is compared
    other = _minimum(0.001, 3, 200.0, 1, 1e-3)
    rich = _minimum(0.002, 3, 2.0, 1, 1e-3)
    got = choose([other, rich], None, 1000.0, **kw)
    assert got.minimum is rich and not got.ambiguous
    assert "significantly worse" in got.rejected[id(other)]
