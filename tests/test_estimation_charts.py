"""Tests of epiopt.estimation.charts: the epipole angle chart, scaled points, pixel scale.

References: the chart's definition ``tan t = L rho`` (design notes, section 3) written
with ``math`` functions, the package's one direction chart
(:func:`epiopt.geometry.epipole_direction_deg`, ``psi = pi/2 - t``), and hand values.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from epiopt.estimation.charts import (
    HALF_PI,
    angle_distance_deg,
    angle_grid,
    canonical_t,
    pixel_scale,
    rho_from_t,
    scaled_points,
    stretch_t,
    t_from_rho,
)
from epiopt.geometry import epipole_direction_deg

L = 400.0
RHOS = np.array([-0.02, -1e-3, -1e-6, 0.0, 2e-6, 3e-4, 0.05])


def test_t_and_rho_are_inverse_charts():
    t = t_from_rho(RHOS, L)
    np.testing.assert_allclose(t, [math.atan(L * r) for r in RHOS], rtol=1e-15, atol=0)
    assert np.all(np.abs(t) < HALF_PI)
    np.testing.assert_allclose(rho_from_t(t, L), RHOS, rtol=1e-13, atol=1e-300)
    assert rho_from_t(0.0, L) == 0.0 and t_from_rho(0.0, L) == 0.0
    # the principal point is an ordinary point of the angle chart, not of rho
    assert abs(rho_from_t(HALF_PI, L)) > 1e10


def test_the_direction_is_the_geometry_chart():
    """``psi = pi/2 - t``: the grid's angle and the package's epipole direction agree."""
    psi = epipole_direction_deg(RHOS, L)
    np.testing.assert_allclose(psi, 90.0 - np.degrees(t_from_rho(RHOS, L)), atol=1e-12)
    assert epipole_direction_deg(0.0, L) == 90.0


@given(st.floats(-50.0, 50.0))
def test_canonical_t_is_the_same_line_in_the_canonical_chart(t):
    c = float(canonical_t(t))
    assert -HALF_PI <= c < HALF_PI
    k = (t - c) / math.pi
    assert abs(k - round(k)) < 1e-9
    # the same homogeneous point: (cos t, sin t) and (cos c, sin c) are parallel
    assert abs(math.cos(t) * math.sin(c) - math.sin(t) * math.cos(c)) < 1e-9


@pytest.mark.parametrize("n", [4, 7, 48])
def test_angle_grid_is_periodic_with_the_principal_point_and_infinity(n):
    g = angle_grid(n)
    assert g.size == n and g[0] == -HALF_PI
    np.testing.assert_allclose(np.diff(g), math.pi / n, rtol=1e-12)
    assert g[-1] + math.pi / n == pytest.approx(HALF_PI)
    if n % 2 == 0:
        assert np.min(np.abs(g)) < 1e-15  # the epipole at infinity is a node


def test_stretch_t_changes_the_scale_of_the_chart():
    """The angle of ``rho`` in the chart of ``L_g`` maps to its angle in the chart of ``L``."""
    lg = 37.0
    tg = t_from_rho(RHOS, lg)
    np.testing.assert_allclose(stretch_t(tg, L / lg), t_from_rho(RHOS, L), rtol=1e-12,
                               atol=1e-15)
    # the principal point stays there and cos t >= 0
    t = stretch_t(np.array([-HALF_PI, 0.0, 1.0, -1.4]), 5.0)
    assert t[0] == pytest.approx(-HALF_PI) and t[1] == 0.0
    assert np.all(np.cos(t) >= -1e-16)


def test_angle_distance_is_between_lines():
    assert angle_distance_deg(1.0, 179.0) == pytest.approx(2.0)
    assert angle_distance_deg(0.0, 90.0) == pytest.approx(90.0)
    assert angle_distance_deg(10.0, 370.0) == pytest.approx(0.0)
    d = angle_distance_deg(np.array([5.0, 175.0]), np.array([175.0, 5.0]))
    np.testing.assert_allclose(d, [10.0, 10.0])


def test_scaled_points_are_centred_and_divided_by_the_scale():
    pts = np.array([[160.0, 120.0], [200.0, 100.0]])
    np.testing.assert_array_equal(scaled_points(pts, (160.0, 120.0), 40.0),
                                  [[0.0, 0.0], [1.0, -0.5]])


def test_pixel_scale_prefers_the_scale_then_the_focal_length():
    pp = (160.0, 120.0)
    pts = [np.array([[150.0, 110.0], [170.0, 130.0]])]
    assert pixel_scale(pp, pts, focal=400.0, scale=250.0) == 250.0
    assert pixel_scale(pp, pts, focal=400.0) == 400.0
    assert pixel_scale(pp, pts) == 320.0  # 2 max(u0, v0): the image width
    far = [np.array([[-600.0, 120.0], [170.0, 130.0]])]
    assert pixel_scale(pp, far) == 760.0  # the contours' extent from the principal point
    assert pixel_scale((0.2, 0.1), [np.array([[0.0, 0.0], [0.5, 0.3]])]) == 1.0


def test_rho_from_t_of_a_number_is_that_of_an_array():
    """The scalar path (math) gives the numbers of the array path (numpy), 0 at t = 0 and
    inf where cos t vanishes included."""
    rft = rho_from_t
    t = np.r_[np.random.default_rng(8).uniform(-1.6, 1.6, 500), 0.0, -0.0, 1e-300]
    got = np.array([rft(float(x), 321.5) for x in t])
    np.testing.assert_array_equal(got, rft(t, 321.5))
    assert rft(0.0, 2.0).ndim == 0 and float(rft(0.0, 2.0)) == 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        ref = np.where(np.abs(np.cos(math.pi / 2)) > 1e-300,
                       np.sin(math.pi / 2) / np.cos(math.pi / 2), np.inf) / 2.0
    assert float(rft(math.pi / 2, 2.0)) == float(ref)
