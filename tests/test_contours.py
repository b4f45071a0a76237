"""Tests of epiopt.contours: closed uniform cubic B-splines, fits, CasADi evaluation.

References are independent of the code under test: exact ellipses (conic matrices and
their parametric form, with the exact point-to-ellipse distance), finite differences,
the normal equations of least squares, the area of an ellipse (pi a b), and scipy's
cardinal cubic B-spline for the basis.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import interpolate

from epiopt.contours import (
    N_CTRL_LADDER,
    RMS_TARGET,
    ClosedBSpline,
    bspline_basis,
    bspline_function,
    casadi_bspline,
    choose_n_ctrl,
    fit_closed_bspline,
)
from epiopt.errors import ContourError


# ---------------------------------------------------------------------------------------
# exact ellipses (independent of the package)
# ---------------------------------------------------------------------------------------
def ellipse_points(cx, cy, a, b, phi, n, *, t0=0.0, clockwise=False):
    """``n`` points of the ellipse, uniform in the eccentric angle, pixels."""
    t = t0 + np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    if clockwise:
        t = -t
    c, s = math.cos(phi), math.sin(phi)
    x, y = a * np.cos(t), b * np.sin(t)
    return np.c_[cx + c * x - s * y, cy + s * x + c * y]


def ellipse_distance(points, cx, cy, a, b, phi):
    """Exact Euclidean distance of points to the ellipse (Newton on the foot point)."""
    c, s = math.cos(phi), math.sin(phi)
    d = np.asarray(points, float) - [cx, cy]
    q = np.c_[c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]]
    grid = np.linspace(0, 2 * np.pi, 360, endpoint=False)
    e = np.c_[a * np.cos(grid), b * np.sin(grid)]
    t = grid[np.argmin(((q[:, None, :] - e[None]) ** 2).sum(-1), axis=1)]
    for _ in range(30):
        x, y = a * np.cos(t), b * np.sin(t)
        dx, dy = -a * np.sin(t), b * np.cos(t)
        f = (x - q[:, 0]) * dx + (y - q[:, 1]) * dy
        fp = dx * dx + dy * dy - (x - q[:, 0]) * x - (y - q[:, 1]) * y
        t = t - f / fp
    return np.hypot(a * np.cos(t) - q[:, 0], b * np.sin(t) - q[:, 1])


ELL = (160.0, 120.0, 30.0, 20.0, 0.3)  # a 60 x 40 px ellipse in a 320 x 240 image


@pytest.fixture(scope="module")
def spline24():
    return fit_closed_bspline(ellipse_points(*ELL, 400), n_ctrl=24)


# ---------------------------------------------------------------------------------------
# fitting
# ---------------------------------------------------------------------------------------
def test_fit_converges_at_cubic_rate():
    pts = ellipse_points(*ELL, 3000)
    errs = []
    for n in (12, 24, 48):
        sp = fit_closed_bspline(pts, n_ctrl=n)
        errs.append(ellipse_distance(sp.sample(4000), *ELL).max())
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    # a cubic spline approximates a smooth curve with error O(h^4)
    assert np.all(rates > 3.5), (errs, rates)
    assert errs[-1] < 1e-3


def test_fit_is_least_squares_on_uniform_knots(spline24):
    pts = ellipse_points(*ELL, 400)
    n = spline24.n_ctrl
    np.testing.assert_array_equal(spline24.knots, (np.arange(n + 7) - 3) / n)
    s = spline24.data_parameters
    # design matrix from the basis: the spline whose control points are unit vectors
    basis = np.empty((s.size, n))
    for j in range(n):
        e = np.zeros((n, 2))
        e[j, 0] = 1.0
        basis[:, j] = ClosedBSpline(e).evaluate(s)[:, 0]
    resid = basis @ spline24.ctrl - pts
    # normal equations of least squares: residual orthogonal to every basis function
    assert np.abs(basis.T @ resid).max() < 1e-9 * np.abs(pts).max()
    # and the same solution as an independent dense least-squares solve
    sol, *_ = np.linalg.lstsq(basis, pts, rcond=None)
    np.testing.assert_allclose(spline24.ctrl, sol, atol=1e-9)
    np.testing.assert_allclose(spline24.rms_residual,
                               math.sqrt(np.mean(np.sum(resid**2, axis=1))), rtol=1e-9)


def test_data_parameters_are_normalised_chord_length(spline24):
    pts = ellipse_points(*ELL, 400)
    chords = np.hypot(*(np.roll(pts, -1, axis=0) - pts).T)
    expected = np.r_[0.0, np.cumsum(chords)[:-1]] / chords.sum()
    np.testing.assert_allclose(spline24.data_parameters, expected, atol=1e-14)
    # the first point sits at s = 0 (to the fit accuracy)
    assert np.hypot(*(spline24.evaluate(0.0) - pts[0])) < 0.05


@pytest.mark.parametrize("clockwise", [False, True])
def test_orientation_and_area(clockwise):
    a, b = ELL[2], ELL[3]
    pts = ellipse_points(*ELL, 300, clockwise=clockwise)
    sp = fit_closed_bspline(pts, n_ctrl=32)
    assert sp.area > 0
    np.testing.assert_allclose(sp.area, math.pi * a * b, rtol=1e-4)
    # positive shoelace area of a dense sample too
    p = sp.sample(2000)
    shoelace = 0.5 * np.sum(p[:, 0] * np.roll(p[:, 1], -1) - p[:, 1] * np.roll(p[:, 0], -1))
    assert shoelace > 0
    # the same curve either way
    assert ellipse_distance(sp.sample(500), *ELL).max() < 0.01


def test_area_is_greens_formula_on_scipys_evaluation(spline24):
    """area (cached Gauss-node matrices) against a dense quadrature of Green's formula
    on scipy's evaluation of the same spline."""
    s = (np.arange(200000) + 0.5) / 200000
    x, dx = spline24.evaluate(s), spline24.evaluate(s, 1)
    green = 0.5 * np.mean(x[:, 0] * dx[:, 1] - x[:, 1] * dx[:, 0])
    assert spline24.area == pytest.approx(green, rel=1e-9)


def test_closing_point_is_tolerated():
    pts = ellipse_points(*ELL, 200)
    a = fit_closed_bspline(pts, n_ctrl=16)
    b = fit_closed_bspline(np.vstack([pts, pts[:1]]), n_ctrl=16)
    np.testing.assert_allclose(a.ctrl, b.ctrl, atol=1e-12)


def test_automatic_choice_on_exact_samples():
    pts = ellipse_points(*ELL, 400)
    n, info = choose_n_ctrl(pts)
    assert n in N_CTRL_LADDER
    sp = fit_closed_bspline(pts)
    assert sp.n_ctrl == n
    assert sp.rms_residual <= RMS_TARGET
    smaller = [m for m in N_CTRL_LADDER if m < n]
    if smaller:  # the smallest ladder value that reaches the target
        assert fit_closed_bspline(pts, n_ctrl=smaller[-1]).rms_residual > RMS_TARGET
    assert ellipse_distance(sp.sample(2000), *ELL).max() < 3 * RMS_TARGET


@pytest.mark.parametrize("noise", [0.0, 0.3])
def test_automatic_fit_makes_only_the_fits_its_choice_needs(monkeypatch, noise):
    """The fit of a frame: the richest admissible fit (the noise level), then the ladder
    upwards until one is accepted; the same spline as fitting that value directly, and the
    same choice as :func:`choose_n_ctrl`, which reports every fit."""
    import epiopt.contours as contours

    pts = ellipse_points(*ELL, 400) + np.random.default_rng(3).normal(0.0, noise, (400, 2))
    n, info = choose_n_ctrl(pts)
    assert len(info["rms"]) == len(N_CTRL_LADDER)  # every admissible value: 400 >= 2 * 64
    calls = []
    real = contours._lsq_fit

    def counting(p, u, n_ctrl):
        calls.append(n_ctrl)
        return real(p, u, n_ctrl)

    monkeypatch.setattr(contours, "_lsq_fit", counting)
    sp = fit_closed_bspline(pts)
    assert sp.n_ctrl == n
    assert n < N_CTRL_LADDER[-1]  # a choice below the richest, so that fits are spared
    assert calls == [N_CTRL_LADDER[-1]] + [m for m in N_CTRL_LADDER[:-1] if m <= n]
    monkeypatch.setattr(contours, "_lsq_fit", real)
    direct = fit_closed_bspline(pts, n_ctrl=n)
    np.testing.assert_allclose(sp.ctrl, direct.ctrl, atol=1e-12)
    assert sp.rms_residual == pytest.approx(direct.rms_residual, rel=1e-12)


def test_automatic_choice_on_noisy_samples_denoises():
    rng = np.random.default_rng(7)
    sigma = 0.2
    pts = ellipse_points(*ELL, 300) + sigma * rng.standard_normal((300, 2))
    n, info = choose_n_ctrl(pts)
    # noise estimated (normal component, the tangential one is absorbed by the
    # chord-length parametrisation) to 25 %
    assert abs(info["noise"] - sigma) < 0.25 * sigma
    assert n < max(N_CTRL_LADDER)
    sp = fit_closed_bspline(pts)
    truth = ellipse_distance(sp.sample(2000), *ELL)
    rich = ellipse_distance(fit_closed_bspline(pts, n_ctrl=64).sample(2000), *ELL)
    # fewer control points average the noise out: closer to the truth than the noise
    assert np.sqrt(np.mean(truth**2)) < 0.5 * sigma
    assert np.sqrt(np.mean(truth**2)) < np.sqrt(np.mean(rich**2))


def test_smoothing_on_fixed_uniform_knots():
    rng = np.random.default_rng(11)
    sigma = 0.2
    pts = ellipse_points(*ELL, 300) + sigma * rng.standard_normal((300, 2))
    lsq = fit_closed_bspline(pts, n_ctrl=64)
    smooth = fit_closed_bspline(pts, n_ctrl=64, smoothing="auto")
    assert smooth.n_ctrl == 64
    np.testing.assert_array_equal(smooth.knots, lsq.knots)
    assert smooth.rms_residual > lsq.rms_residual
    err_l = ellipse_distance(lsq.sample(2000), *ELL)
    err_s = ellipse_distance(smooth.sample(2000), *ELL)
    assert np.sqrt(np.mean(err_s**2)) < np.sqrt(np.mean(err_l**2))
    # an explicit target RMS residual is met (FITPACK tolerance 0.1 %)
    target = 1.2 * lsq.rms_residual
    sp = fit_closed_bspline(pts, n_ctrl=64, smoothing=target)
    np.testing.assert_allclose(sp.rms_residual, target, rtol=2e-3)
    # a target below the least-squares residual leaves the least-squares fit
    sp = fit_closed_bspline(pts, n_ctrl=64, smoothing=0.5 * lsq.rms_residual)
    np.testing.assert_allclose(sp.ctrl, lsq.ctrl, atol=1e-12)


# ---------------------------------------------------------------------------------------
# numeric evaluation
# ---------------------------------------------------------------------------------------
def test_derivatives_match_finite_differences(spline24):
    s = np.linspace(-0.3, 1.3, 97)
    h = 1e-5
    for der in (1, 2, 3):
        fd = (spline24.evaluate(s + h, der - 1) - spline24.evaluate(s - h, der - 1)) / (2 * h)
        scale = np.abs(spline24.evaluate(s, der)).max()
        # the third derivative jumps at knots (finite differences of x' and x'' are
        # only first-order accurate there): keep samples away from them
        keep = np.abs(s * 24 - np.round(s * 24)) > 1e-3 if der >= 2 else slice(None)
        np.testing.assert_allclose(spline24.evaluate(s, der)[keep], fd[keep],
                                   atol=1e-6 * scale)


def test_periodic_and_c2_across_the_seam(spline24):
    s = np.linspace(0, 1, 37)
    for der in (0, 1, 2):
        np.testing.assert_allclose(spline24.evaluate(s + 1, der), spline24.evaluate(s, der),
                                   atol=1e-9)
        np.testing.assert_allclose(spline24.evaluate(-1e-12, der),
                                   spline24.evaluate(1e-12, der), atol=1e-6)
    # vectorised shapes
    assert spline24.evaluate(np.zeros((3, 4))).shape == (3, 4, 2)
    assert spline24.evaluate(0.5).shape == (2,)


def test_reversed_is_the_same_curve_backwards(spline24):
    r = spline24.reversed()
    s = np.linspace(0, 1, 50)
    np.testing.assert_allclose(r.evaluate(s), spline24.evaluate(-s), atol=1e-12)
    np.testing.assert_allclose(r.area, -spline24.area, rtol=1e-12)


def test_coefficients_layout_round_trip(spline24):
    c = spline24.coefficients
    n = spline24.n_ctrl
    assert c.shape == (2 * n,)
    np.testing.assert_array_equal(c[:n], spline24.ctrl[:, 0])
    np.testing.assert_array_equal(c[n:], spline24.ctrl[:, 1])
    back = ClosedBSpline.from_coefficients(c)
    np.testing.assert_array_equal(back.ctrl, spline24.ctrl)


# ---------------------------------------------------------------------------------------
# the uniform cubic basis
# ---------------------------------------------------------------------------------------
#: Local parameters of one knot span, both ends of [0, 1) included.
F_SPAN = np.r_[np.linspace(0.0, 1.0, 201)[:-1], 1.0 - 2**-52]


def test_bspline_basis_is_a_partition_of_unity():
    w = np.array(bspline_basis(F_SPAN))
    assert w.shape == (4, F_SPAN.size)
    np.testing.assert_allclose(w.sum(axis=0), 1.0, rtol=0.0, atol=1e-15)  # a few ulps
    assert np.all(w >= 0.0)
    # the derivatives of a constant sum vanish
    for der in (1, 2):
        np.testing.assert_allclose(np.sum(bspline_basis(F_SPAN, der), axis=0), 0.0,
                                   atol=1e-14)


def test_bspline_basis_is_the_cardinal_cubic_bspline():
    """Reference: scipy's B-spline on the knots -2..2, at f + 1, f, f - 1, f - 2."""
    beta = interpolate.BSpline.basis_element(np.arange(-2.0, 3.0), extrapolate=False)
    for der in (0, 1, 2):
        b = beta.derivative(der) if der else beta
        ref = np.array([b(F_SPAN + 1.0), b(F_SPAN), b(F_SPAN - 1.0), b(F_SPAN - 2.0)])
        np.testing.assert_allclose(np.array(bspline_basis(F_SPAN, der)), ref, rtol=0.0,
                                   atol=1e-14)


def test_bspline_basis_derivatives_match_finite_differences():
    f = np.linspace(0.05, 0.95, 19)
    h = 1e-6
    for der in (1, 2):
        fd = (np.array(bspline_basis(f + h, der - 1))
              - np.array(bspline_basis(f - h, der - 1))) / (2 * h)
        np.testing.assert_allclose(np.array(bspline_basis(f, der)), fd, rtol=0.0, atol=1e-8)


def test_bspline_basis_is_vectorised_and_symbolic():
    f = np.random.default_rng(1).uniform(0.0, 1.0, (3, 5))
    fs = ca.SX.sym("f")
    for der in (0, 1, 2):
        w = bspline_basis(f, der)
        assert all(wk.shape == f.shape for wk in w)
        fn = ca.Function("w", [fs], list(bspline_basis(fs, der)))
        for (i, j), fij in np.ndenumerate(f):
            got = [float(v) for v in fn(fij)]
            np.testing.assert_allclose(got, [wk[i, j] for wk in w], rtol=1e-15, atol=1e-16)
    with pytest.raises(ContourError):
        bspline_basis(0.5, 3)


# ---------------------------------------------------------------------------------------
# CasADi
# ---------------------------------------------------------------------------------------
def _special_parameters(n):
    knots = np.arange(-n, 2 * n + 1) / n  # exactly at knots, including the seam
    return np.r_[knots, 1 - 1e-17, -1e-17, 1 - 2**-52, 0.123456789, 2.7, -3.4]


@pytest.mark.parametrize("sym", [ca.SX, ca.MX])
def test_casadi_matches_numpy(spline24, sym):
    n = spline24.n_ctrl
    s = sym.sym("s")
    c = sym.sym("c", 2 * n)
    exprs = [casadi_bspline(s, c, n, der) for der in (0, 1, 2)]
    jac1 = ca.jacobian(exprs[0], s)
    jac2 = ca.jacobian(jac1, s)
    f = ca.Function("f", [s, c], [*exprs, jac1, jac2])
    rng = np.random.default_rng(0)
    params = np.r_[_special_parameters(n), rng.uniform(-2, 3, 100)]
    for si in params:
        out = [np.array(v).ravel() for v in f(si, spline24.coefficients)]
        for der in (0, 1, 2):
            ref = spline24.evaluate(si, der)
            scale = max(1.0, np.abs(spline24.evaluate(np.linspace(0, 1, 50), der)).max())
            assert np.abs(out[der] - ref).max() < 1e-12 * scale * 10, (si, der)
        # algorithmic derivatives of the point agree with the explicit derivatives
        np.testing.assert_allclose(out[3], out[1], atol=1e-9)
        np.testing.assert_allclose(out[4], out[2], atol=1e-7)


def test_bspline_function_is_cached_and_named():
    f = bspline_function(16)
    assert f is bspline_function(16)
    assert f.name() == "closed_bspline_16"
    assert f.name_in() == ["s", "coeffs"]
    assert f.name_out() == ["x", "dx", "ddx"]
    assert f.size_in(1) == (32, 1)
    assert f.size_out(0) == (2, 1)


def test_casadi_rejects_bad_sizes():
    with pytest.raises(ContourError):
        casadi_bspline(0.1, np.zeros(10), 6)
    with pytest.raises(ContourError):
        casadi_bspline(ca.SX.sym("s", 2), ca.SX.sym("c", 12), 6)
    with pytest.raises(ContourError):
        casadi_bspline(0.1, np.zeros(12), 6, der=3)
    with pytest.raises(ContourError):
        bspline_function(3)


def test_one_nlp_serves_every_contour():
    """IPOPT with s a decision variable and the coefficients a parameter (exact Hessian)."""
    n = 24
    s = ca.MX.sym("s")
    c = ca.MX.sym("c", 2 * n)
    x = casadi_bspline(s, c, n)
    solver = ca.nlpsol("top", "ipopt", {"x": s, "p": c, "f": x[1]},
                       {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                        "ipopt.tol": 1e-12})
    for ell in [(160, 120, 30, 20, 0.3), (100, 150, 25, 10, -0.7)]:
        sp = fit_closed_bspline(ellipse_points(*ell, 400), n_ctrl=n)
        grid = np.linspace(0, 1, 20000, endpoint=False)
        s0 = grid[np.argmin(sp.evaluate(grid)[:, 1])]
        sol = solver(x0=s0 + 0.01, p=sp.coefficients)
        assert solver.stats()["success"]
        s_opt = float(sol["x"])
        # the top of the contour: v' = 0 and v'' > 0, and v matches the dense grid minimum
        assert abs(sp.evaluate(s_opt, 1)[1]) < 1e-6
        assert sp.evaluate(s_opt, 2)[1] > 0
        assert float(sol["f"]) <= sp.evaluate(s0)[1] + 1e-9
        # and the exact top of the ellipse (cy - sqrt(a^2 sin^2 + b^2 cos^2))
        cx, cy, a, b, phi = ell
        top = cy - math.hypot(a * math.sin(phi), b * math.cos(phi))
        assert abs(float(sol["f"]) - top) < 0.05


# ---------------------------------------------------------------------------------------
# bad input
# ---------------------------------------------------------------------------------------
def test_bad_input_raises_contour_error():
    pts = ellipse_points(*ELL, 100)
    bad = pts.copy()
    bad[5, 1] = np.nan
    with pytest.raises(ContourError, match="finite"):
        fit_closed_bspline(bad)
    with pytest.raises(ContourError, match="at least"):
        fit_closed_bspline(pts[:5])
    line = np.c_[np.linspace(0, 10, 50), np.linspace(0, 5, 50)]
    with pytest.raises(ContourError, match="area"):
        fit_closed_bspline(np.vstack([line, line[::-1]]))
    with pytest.raises(ContourError, match="area"):
        fit_closed_bspline(np.zeros((20, 2)))
    with pytest.raises(ContourError, match="shape"):
        fit_closed_bspline(np.zeros((20, 3)))
    with pytest.raises(ContourError):
        fit_closed_bspline(pts, n_ctrl=3)
    with pytest.raises(ContourError):
        fit_closed_bspline(pts, n_ctrl=101)
    with pytest.raises(ContourError):
        fit_closed_bspline(pts, n_ctrl=12.5)
    with pytest.raises(ContourError):
        fit_closed_bspline(pts, smoothing=-1.0)
    with pytest.raises(ContourError):
        fit_closed_bspline(pts, smoothing="lots")
    with pytest.raises(ContourError, match="too few"):
        fit_closed_bspline(pts[:20])  # 20 points < 2 * 12 for the automatic choice
    with pytest.raises(ContourError):
        ClosedBSpline(np.full((6, 2), np.inf))


def test_data_gap_larger_than_knot_spans_raises():
    pts = ellipse_points(*ELL, 200)
    keep = np.r_[0:60, 140:200]  # remove 40 % of the contour in one gap
    with pytest.raises(ContourError, match="failed"):
        fit_closed_bspline(pts[keep], n_ctrl=64)


# ---------------------------------------------------------------------------------------
# property: random ellipses of image size
# ---------------------------------------------------------------------------------------
@settings(max_examples=25, deadline=None)
@given(
    a=st.floats(10, 40), ratio=st.floats(0.3, 1.0), phi=st.floats(-math.pi, math.pi),
    t0=st.floats(0, 2 * math.pi), clockwise=st.booleans(),
)
def test_random_ellipses_fit_well(a, ratio, phi, t0, clockwise):
    ell = (160.0, 120.0, a, a * ratio, phi)
    pts = ellipse_points(*ell, 300, t0=t0, clockwise=clockwise)
    sp = fit_closed_bspline(pts, n_ctrl=48)
    assert sp.area > 0
    err = ellipse_distance(sp.sample(1000), *ell).max()
    # bound from the curvature: a cubic fit error ~ (h / R_min)^4 R_min
    r_min = (a * ratio) ** 2 / a
    h = 2 * math.pi * a / 48
    assert err < 0.01 * r_min * (h / r_min) ** 4 + 1e-4


def test_samples_are_evaluated_once_per_number_and_returned_as_copies(monkeypatch):
    """Reference: the curve evaluated at k / n. A second sample(n) does not evaluate again
    (the desired view's contours are sampled at every frame), and writing into a returned
    array does not change the next one."""
    t = np.linspace(0.0, 2.0 * np.pi, 200, endpoint=False)
    spline = fit_closed_bspline(np.column_stack([50 + 30 * np.cos(t), 40 + 20 * np.sin(t)]),
                                n_ctrl=12)
    calls = []
    real = ClosedBSpline.evaluate

    def counting(self, s, der=0):
        calls.append(der)
        return real(self, s, der)

    monkeypatch.setattr(ClosedBSpline, "evaluate", counting)
    first = spline.sample(96)
    np.testing.assert_array_equal(first, real(spline, np.arange(96) / 96))
    first[:] = 0.0
    again = spline.sample(96)
    np.testing.assert_array_equal(again, real(spline, np.arange(96) / 96))
    assert len(calls) == 1
    assert spline.sample(48).shape == (48, 2) and len(calls) == 2


def test_next_is_numpy_roll_backwards():
    """Reference: numpy.roll(p, -1, axis=0)."""
    from epiopt.contours import _next

    p = np.arange(14.0).reshape(7, 2)
    np.testing.assert_array_equal(_next(p), np.roll(p, -1, axis=0))
