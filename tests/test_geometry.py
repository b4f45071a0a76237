"""Planar epipolar geometry against an independent computation.

The reference projects the other camera's centre with a camera matrix built here from
the stated convention (axes z_c = (cos a, sin a, 0), x_c = (sin a, -cos a, 0),
y_c = (0, 0, -1)), not with the package's own rotation or projection functions.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from epiopt import Camera, DegenerateGeometryError, EpioptError, PlanarPose
from epiopt import geometry as g

coords = st.floats(-5.0, 5.0, allow_nan=False)
angles = st.floats(-math.pi, math.pi, allow_nan=False)
focals = st.floats(50.0, 2000.0)
centres = st.floats(-300.0, 300.0)


def reference_camera_matrix(camera: Camera, pose: PlanarPose) -> np.ndarray:
    a = pose.alpha
    x_c = [math.sin(a), -math.cos(a), 0.0]
    y_c = [0.0, 0.0, -1.0]
    z_c = [math.cos(a), math.sin(a), 0.0]
    R_cw = np.array([x_c, y_c, z_c])  # rows: world -> camera
    C = np.array([pose.x, pose.y, 0.0])
    K = np.array([[camera.fu, 0, camera.u0], [0, camera.fv, camera.v0], [0, 0, 1.0]])
    return K @ np.hstack([R_cw, (-R_cw @ C)[:, None]])


def reference_epipole(camera, pose, other):
    return reference_camera_matrix(camera, pose) @ np.array([other.x, other.y, 0.0, 1.0])


poses = st.builds(PlanarPose, coords, coords, angles)
cameras = st.builds(Camera, focals, focals, centres, centres)


@settings(max_examples=300, deadline=None)
@given(cameras, poses, poses)
def test_epipoles_match_projection_of_other_centre(camera, actual, desired):
    assume(math.hypot(actual.x - desired.x, actual.y - desired.y) > 1e-3)
    ref_a = reference_epipole(camera, actual, desired)
    ref_d = reference_epipole(camera, desired, actual)
    # stay away from the epipole at infinity, where pixel coordinates do not exist
    for ref in (ref_a, ref_d):
        assume(abs(ref[2]) > 1e-6 * np.linalg.norm(ref))
    e_a, e_d = g.epipoles(camera, actual, desired)
    np.testing.assert_allclose(e_a, ref_a / ref_a[2], rtol=1e-9, atol=1e-9 * max(1.0, abs(e_a[0])))
    np.testing.assert_allclose(e_d, ref_d / ref_d[2], rtol=1e-9, atol=1e-9 * max(1.0, abs(e_d[0])))
    de_a, de_d = g.epipole_displacements(camera, actual, desired)
    assert de_a == pytest.approx(ref_a[0] / ref_a[2] - camera.u0, rel=1e-9, abs=1e-9)
    assert de_d == pytest.approx(ref_d[0] / ref_d[2] - camera.u0, rel=1e-9, abs=1e-9)
    assume(abs(de_a) > 1e-9 and abs(de_d) > 1e-9)
    rho_a, rho_d = g.inverse_displacements(camera, actual, desired)
    assert rho_a == pytest.approx(1.0 / de_a, rel=1e-9)
    assert rho_d == pytest.approx(1.0 / de_d, rel=1e-9)


@settings(max_examples=200, deadline=None)
@given(cameras, poses, poses, st.lists(st.tuples(coords, coords, coords), min_size=5, max_size=5))
def test_fundamental_matrix_identities(camera, actual, desired, points):
    assume(math.hypot(actual.x - desired.x, actual.y - desired.y) > 1e-2)
    F = g.fundamental_matrix(camera, actual, desired)
    Pa = reference_camera_matrix(camera, actual)
    Pd = reference_camera_matrix(camera, desired)
    for X in points:
        Xh = np.array([*X, 1.0])
        xa, xd = Pa @ Xh, Pd @ Xh
        if min(np.linalg.norm(xa), np.linalg.norm(xd)) < 1e-9:
            continue  # a point at a camera centre has no image
        xa, xd = xa / np.linalg.norm(xa), xd / np.linalg.norm(xd)
        assert abs(xd @ F @ xa) <= 1e-9 * np.linalg.norm(F)
    ea = reference_epipole(camera, actual, desired)
    ed = reference_epipole(camera, desired, actual)
    assert np.linalg.norm(F @ ea) <= 1e-9 * np.linalg.norm(F) * np.linalg.norm(ea)
    assert np.linalg.norm(ed @ F) <= 1e-9 * np.linalg.norm(F) * np.linalg.norm(ed)
    assert np.linalg.matrix_rank(F / np.linalg.norm(F), tol=1e-9) == 2


def test_essential_matrix_maps_actual_to_desired_coordinates():
    rng = np.random.default_rng(3)
    for _ in range(50):
        a = PlanarPose(*rng.uniform(-2, 2, 2), rng.uniform(-math.pi, math.pi))
        d = PlanarPose(*rng.uniform(-2, 2, 2), rng.uniform(-math.pi, math.pi))
        E = g.essential_matrix(a, d)
        unit = Camera(1, 1, 0, 0)
        X = np.array([*rng.uniform(-3, 3, 3), 1.0])
        xa = reference_camera_matrix(unit, a) @ X
        xd = reference_camera_matrix(unit, d) @ X
        scale = np.linalg.norm(xa) * np.linalg.norm(xd) * np.linalg.norm(E)
        assert abs(xd @ E @ xa) < 1e-10 * scale


@pytest.mark.parametrize("symbol", [ca.SX, ca.MX])
def test_symbolic_path_agrees_with_numeric_path(symbol):
    camera = Camera(412.0, 398.0, 155.0, 118.0)
    q = symbol.sym("q", 6)
    actual, desired = PlanarPose(q[0], q[1], q[2]), PlanarPose(q[3], q[4], q[5])
    rho_a, rho_d = g.inverse_displacements(camera, actual, desired)
    de_a, de_d = g.epipole_displacements(camera, actual, desired)
    m_a, m_s = g.symmetry_measures(rho_a, rho_d)
    e_a, e_d = g.epipoles(camera, actual, desired)
    F = g.fundamental_matrix(camera, actual, desired)
    f = ca.Function(
        "geom", [q], [rho_a, rho_d, de_a, de_d, m_a, m_s, e_a, e_d, ca.reshape(F, 9, 1)]
    )
    rng = np.random.default_rng(7)
    for _ in range(100):
        v = np.concatenate([rng.uniform(-2, 2, 2), rng.uniform(-3, 3, 1),
                            rng.uniform(-2, 2, 2), rng.uniform(-3, 3, 1)])
        a, d = PlanarPose(*v[:3]), PlanarPose(*v[3:])
        out = [np.asarray(o).ravel() for o in f(v)]
        num_rho = g.inverse_displacements(camera, a, d)
        num_de = g.epipole_displacements(camera, a, d)
        num_m = g.symmetry_measures(*num_rho)
        np.testing.assert_allclose([o[0] for o in out[:6]], [*num_rho, *num_de, *num_m],
                                   rtol=1e-9)
        num_e = g.epipoles(camera, a, d)
        for sym_e, n_e in zip(out[6:8], num_e):
            np.testing.assert_allclose(sym_e / sym_e[2], n_e, rtol=1e-9)
        F_num = g.fundamental_matrix(camera, a, d)
        np.testing.assert_allclose(out[8].reshape(3, 3, order="F"), F_num, rtol=1e-9,
                                   atol=1e-12 * np.abs(F_num).max())


def test_camera_validation():
    with pytest.raises(EpioptError, match="positive"):
        Camera(0.0, 400, 160, 120)
    with pytest.raises(EpioptError, match="positive"):
        Camera(400, -1.0, 160, 120)
    with pytest.raises(EpioptError, match="finite"):
        Camera(float("nan"), 400, 160, 120)
    with pytest.raises(EpioptError, match="width"):
        Camera(400, 400, 160, 120, width=0)
    np.testing.assert_array_equal(Camera(400, 410, 160, 120).K,
                                  [[400, 0, 160], [0, 410, 120], [0, 0, 1]])


@given(st.sampled_from([math.nan, math.inf, -math.inf]), st.integers(0, 2))
def test_non_finite_pose_is_refused(bad, which):
    values = [0.1, 0.2, 0.3]
    values[which] = bad
    with pytest.raises(EpioptError, match="finite"):
        PlanarPose(*values)


@given(poses, angles)
def test_coincident_centres_raise(pose, other_alpha):
    other = PlanarPose(pose.x, pose.y, other_alpha)
    camera = Camera(400, 400, 160, 120)
    for fn in (g.epipoles, g.epipole_displacements, g.inverse_displacements):
        with pytest.raises(DegenerateGeometryError, match="coincide"):
            fn(camera, pose, other)


@given(angles, st.floats(0.01, 10.0), st.floats(-math.pi, math.pi))
def test_parallel_optical_axes_are_well_defined(alpha, dist, direction):
    """Same heading: the epipoles are defined; at infinity for a sideways baseline."""
    camera = Camera(400, 400, 160, 120)
    a = PlanarPose(0.0, 0.0, alpha)
    d = PlanarPose(dist * math.cos(direction), dist * math.sin(direction), alpha)
    rho_a, rho_d = g.inverse_displacements(camera, a, d)
    assert not (math.isnan(rho_a) or math.isnan(rho_d))
    # compare with the reference projection wherever the epipole is off the principal point
    ref = reference_epipole(camera, a, d)
    centred = ref[0] - camera.u0 * ref[2]
    if abs(centred) > 1e-9 * np.linalg.norm(ref):
        # the reference loses the digits that u0 ref[2] cancels in ref[0] - u0 ref[2]
        rel = 1e-9 + 1e-14 * (abs(ref[0]) + camera.u0 * abs(ref[2])) / abs(centred)
        assert rho_a == pytest.approx(ref[2] / centred, rel=rel, abs=1e-12)
    with pytest.raises(DegenerateGeometryError, match="parallel"):
        g.relative_configuration(a, d)


def test_epipole_at_infinity_and_at_principal_point():
    camera = Camera(400, 400, 160, 120)
    a = PlanarPose(0.0, 0.0, 0.0)  # looking along +X; image right is -Y
    sideways = PlanarPose(0.0, -1.0, 0.0)
    e_a, e_d = g.epipoles(camera, a, sideways)
    np.testing.assert_array_equal(e_a, [1.0, 0.0, 0.0])  # desired is to the image right
    np.testing.assert_array_equal(e_d, [-1.0, 0.0, 0.0])
    assert g.epipole_displacements(camera, a, sideways) == (math.inf, -math.inf)
    assert g.inverse_displacements(camera, a, sideways) == (0.0, 0.0)
    assert g.symmetry_measures(0.0, 0.0) == (0.0, 0.0)
    ahead = PlanarPose(2.0, 0.0, 0.0)
    assert g.epipole_displacements(camera, a, ahead) == (0.0, 0.0)
    rho = g.inverse_displacements(camera, a, ahead)
    assert all(math.isinf(r) for r in rho)
    with pytest.raises(DegenerateGeometryError, match="aligned"):
        g.symmetry_measures(*rho)
    with pytest.raises(DegenerateGeometryError, match="NaN"):
        g.symmetry_measures(math.nan, 0.0)


def test_wrap_angle():
    assert g.wrap_angle(math.pi) == pytest.approx(math.pi)
    assert g.wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert g.wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    np.testing.assert_allclose(g.wrap_angle(np.array([0.0, 2 * math.pi + 0.1])), [0.0, 0.1])


def test_relative_configuration_recovers_constructed_theta_and_p():
    rng = np.random.default_rng(11)
    for _ in range(100):
        theta = rng.uniform(-3.0, 3.0)
        p = rng.uniform(0.2, 4.0)
        r = rng.uniform(0.3, 3.0)
        phi_a = rng.uniform(-math.pi, math.pi)
        o = rng.uniform(-1, 1, 2)
        a = g.circular_pose(phi_a, p * r, centre=o)
        d = g.circular_pose(phi_a + theta, r, centre=o)
        rel = g.relative_configuration(a, d)
        assert rel["theta"] == pytest.approx(theta, abs=1e-9)
        assert rel["p"] == pytest.approx(p, rel=1e-9)
        assert rel["r_des"] == pytest.approx(r, rel=1e-9)
        np.testing.assert_allclose(rel["o"], o, atol=1e-9)


def test_baseline_angle_error_is_the_angle_between_camera_frame_baselines():
    """Against the angle between the true 3-D baseline lines in the camera frame."""
    rng = np.random.default_rng(21)
    camera = Camera(400.0, 400.0, 160.0, 120.0)
    for _ in range(200):
        a = PlanarPose(*rng.uniform(-2, 2, 2), rng.uniform(-math.pi, math.pi))
        d1 = PlanarPose(*rng.uniform(-2, 2, 2), 0.0)
        d2 = PlanarPose(*rng.uniform(-2, 2, 2), 0.0)
        rho1, _ = g.inverse_displacements(camera, a, d1)
        rho2, _ = g.inverse_displacements(camera, a, d2)
        b1 = np.array([d1.x - a.x, d1.y - a.y])
        b2 = np.array([d2.x - a.x, d2.y - a.y])
        cosang = abs(b1 @ b2) / (np.linalg.norm(b1) * np.linalg.norm(b2))
        expected = math.degrees(math.acos(min(1.0, cosang)))  # lines: mod 180 deg
        assert g.baseline_angle_error(rho1, rho2, camera.fu) == pytest.approx(expected, abs=1e-7)
    assert g.baseline_angle(0.0, 400.0) == 0.0
    assert g.baseline_angle(math.inf, 400.0) == 90.0
    assert math.isnan(g.baseline_angle_error(math.nan, 0.0, 400.0))


# ------------------------------------------------------------- one home for each formula

def test_inverse_displacement_variants():
    from epiopt.geometry import inverse_displacement

    # plain, at the principal point, and with an assumed principal point off by du0:
    # the displacement seen is de - du0, reference computed from de directly
    assert inverse_displacement(2.0, 3.0, 400.0) == pytest.approx(3.0 / 800.0)
    assert inverse_displacement(0.0, -1.0, 400.0) == -math.inf
    de = 400.0 * 2.0 / 3.0
    assert inverse_displacement(2.0, 3.0, 400.0, u0_error=5.0) == pytest.approx(1 / (de - 5.0))
    # symbolic, regularised: z x / (fu (x^2 + eps^2)), finite at x = z = 0
    x, z = ca.SX.sym("x"), ca.SX.sym("z")
    f = ca.Function("f", [x, z], [inverse_displacement(x, z, 400.0, regularisation=1e-3)])
    assert float(f(0.0, 0.0)) == 0.0
    assert float(f(2.0, 3.0)) == pytest.approx(3.0 / 800.0, rel=1e-6)


@given(st.floats(-1e3, 1e3, allow_nan=False))
def test_epipole_direction_and_baseline_angle_are_one_chart(rho):
    from epiopt.geometry import baseline_angle, epipole_direction_deg

    psi = epipole_direction_deg(rho, 400.0)
    assert 0.0 <= psi <= 180.0
    # the baseline line's angle is 90 - psi, folded into (-90, 90]
    folded = (90.0 - psi + 90.0) % 180.0 - 90.0
    assert abs(((baseline_angle(rho, 400.0) - folded) + 90.0) % 180.0 - 90.0) < 1e-9


def test_signed_area_of_a_square():
    from epiopt.geometry import signed_area

    sq = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    assert signed_area(sq) == pytest.approx(4.0) and signed_area(sq[::-1]) == pytest.approx(-4.0)


@pytest.mark.parametrize("rho_a, rho_d", [(2e-3, -5e-4), (0.0, 1e-2), (-3e-3, -3e-3)])
def test_symmetry_measures_of_a_record_are_those_of_the_function(rho_a, rho_d):
    """The mixin of measurements and estimates (m_a, m_s properties) and the function."""

    class Record(g.SymmetryMeasures):
        def __init__(self, rho_a, rho_d):
            self.rho_a, self.rho_d = rho_a, rho_d

    rec = Record(rho_a, rho_d)
    assert (rec.m_a, rec.m_s) == g.symmetry_measures(rho_a, rho_d)
    assert (rec.m_a, rec.m_s) == (rho_a + rho_d, rho_a - rho_d)  # Sections 5 and 5.2
    # unlike the function, a failed record (NaN) has NaN measures instead of an error
    failed = Record(math.nan, rho_d)
    assert math.isnan(failed.m_a) and math.isnan(failed.m_s)


def test_measurements_and_estimates_have_the_symmetry_measures():
    from epiopt.estimation import EstimationResult
    from epiopt.measurement import Measurement

    for record in (Measurement(2e-3, -1e-3),
                   EstimationResult(rho_a=2e-3, rho_d=-1e-3, kappa=1.0, objective=0.0,
                                    success=True)):
        assert isinstance(record, g.SymmetryMeasures)
        assert record.m_a == pytest.approx(1e-3) and record.m_s == pytest.approx(3e-3)
    assert math.isnan(Measurement.failure("no contour").m_s)
