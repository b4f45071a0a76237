"""The analysis helpers of epiopt.stability: cell classes, basin summaries, checked equilibria.

References: outcome tables written out by hand; a basin map built here with a known
converged region; the spurious equilibrium derived by hand (``r_hat = -r tan^2(Delta/2)``
at ``(r, -2 r tan(Delta/2))`` facing away, where the numeric geometry puts both epipoles
at infinity); eigenvalues of a finite-difference Jacobian of the numeric laws
(epiopt.geometry and epiopt.control on floats).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from epiopt import Camera, PlanarPose
from epiopt import geometry as g
from epiopt import stability as st
from epiopt.control import unknown_radius_pose, unknown_radius_rates
from epiopt.records import StopKind

UNIT = Camera(1.0, 1.0, 0.0, 0.0)


@pytest.mark.parametrize("outcome, kind, err, expected", [
    ("converged", StopKind.CONVERGED, 0.01, "converged"),
    ("not converged", StopKind.COMPLETED, 0.05, "translation_left"),
    ("not converged", StopKind.COMPLETED, 120.0, "facing_away"),
    ("not converged", "stalled", 20.0, "stalled"),
    ("not converged", StopKind.COMPLETED, 20.0, "slow"),
    ("not converged", StopKind.COMPLETED, None, "facing_away"),
    ("stopped", "epipole_at_principal_point", 3.0, "principal_point"),
    ("stopped", StopKind.ALIGNED, 3.0, "aligned"),
    ("stopped", StopKind.INTEGRATOR_FAILED, 3.0, "integrator"),
    ("stopped", StopKind.NON_FINITE, 3.0, "other"),
])
def test_classify_by_outcome_and_stop_kind(outcome, kind, err, expected):
    assert st.classify(outcome, kind, err, 0.1) == expected
    assert expected in st.CELL_CLASSES


def _basin(conv: np.ndarray, angles, r_hat0) -> dict:
    """A basin map in its JSON form whose failed cells ended facing away."""
    return {"angles_deg": list(angles), "r_hat0": list(r_hat0),
            "converged": conv.tolist(),
            "outcome": np.where(conv, "converged", "not converged").tolist(),
            "stop_kinds": [["completed"] * conv.shape[1]] * conv.shape[0],
            "orientation_error_deg": np.where(conv, 0.01, 170.0).tolist(),
            "reasons": [["r"] * conv.shape[1]] * conv.shape[0],
            "settings": {"tol_heading_deg": 0.1}}


def test_summary_of_a_map_with_a_known_converged_region():
    angles = [-90.0, -45.0, -10.0, 10.0, 45.0, 90.0]
    r_hat0 = [0.0, 0.5, 1.0, 2.0, 4.0]  # metres, r = 2 m: 0, 0.25, 0.5, 1, 2 r
    A, R0 = np.meshgrid(angles, np.array(r_hat0) / 2.0)
    # converged: |Delta| <= 45 deg for 0.25 r <= r_hat0 <= 1 r, and |Delta| = 90 at 1 r
    conv = ((np.abs(A) <= 45) & (R0 >= 0.25) & (R0 <= 1.0)) | ((np.abs(A) == 90) & (R0 == 1))
    s = st.summarise_basin(_basin(conv, angles, r_hat0), r=2.0, claim_angle_deg=45.0,
                           claim_r_hat0=(0.25, 1.0))
    assert s["fraction_converged"] == pytest.approx(conv.mean())
    assert s["counts"] == {"converged": int(conv.sum()), "facing_away": int((~conv).sum())}
    assert s["max_abs_angle_all_converged_deg"] == 45.0  # 90 fails at 0.25 r, 0.5 r
    assert s["r_hat0_range_all_converged_within_45deg"] == [0.25, 1.0]
    np.testing.assert_array_equal(np.array(s["classes"]) == "converged", conv)
    # nothing converged at r_hat0 = r: no range
    conv[3, :] = False
    s = st.summarise_basin(_basin(conv, angles, r_hat0), r=2.0, claim_angle_deg=45.0)
    assert s["r_hat0_range_all_converged_within_45deg"] is None
    assert s["max_abs_angle_all_converged_deg"] == 0.0


def test_class_differences_name_the_differing_cells():
    angles, r_hat0 = [10.0, 20.0], [1.0, 2.0, 3.0]
    a = _basin(np.ones((3, 2), bool), angles, r_hat0)
    conv = np.ones((3, 2), bool)
    conv[2, 0] = False
    b = _basin(conv, angles, r_hat0)
    for m in (a, b):
        m["summary"] = st.summarise_basin(m)
    assert st.class_differences(a, b) == [{"delta_deg": 10.0, "r_hat0": 3.0,
                                           "vision": "converged", "exact": "facing_away",
                                           "reason": "r"}]
    assert st.class_differences(a, a) == []


def numeric_field(delta, z, law, side, r=1.0, lambda_r=1.0, lambda_a=0.1):
    """(r_hat_dot, psi_dot) of Eq. (19) at controller state z, floats only."""
    ci, desired = g.circular_pose(-delta, r), g.circular_pose(0.0, r)
    pose = PlanarPose(*unknown_radius_pose(-delta, (ci.x, ci.y), z[0], z[1]))
    ra, rd = g.inverse_displacements(UNIT, pose, desired)
    return np.array(unknown_radius_rates(ra + rd, ra - rd, lambda_r, lambda_a, law, side))


@pytest.mark.parametrize("delta_deg", [60.0, -100.0])
def test_closed_form_is_a_rest_point_of_the_numeric_laws(delta_deg):
    delta = math.radians(delta_deg)
    cf = st.spurious_closed_form(delta, r=1.5)
    t = math.tan(delta / 2)
    assert cf["r_hat"] == pytest.approx(-1.5 * t * t)
    assert cf["pose"] == pytest.approx([1.5, -3.0 * t, 0.0])
    # the controller state maps to that pose and both epipoles are at infinity there
    ci = g.circular_pose(-delta, 1.5)
    x, y, a = unknown_radius_pose(-delta, (ci.x, ci.y), cf["r_hat"], cf["psi"])
    assert (x, y) == pytest.approx(cf["pose"][:2], abs=1e-12)
    assert abs(g.wrap_angle(a)) < 1e-12
    for law, side in st.LAW_VARIANTS.values():
        np.testing.assert_allclose(
            numeric_field(delta, [cf["r_hat"], cf["psi"]], law, side, r=1.5), 0.0,
            atol=1e-12)


def test_growth_rates_are_the_eigenvalues_of_a_finite_difference_jacobian():
    delta = math.radians(60.0)
    cf = st.spurious_closed_form(delta)
    z0 = np.array([cf["r_hat"], cf["psi"]])
    for law, side in st.LAW_VARIANTS.values():
        h = 1e-6
        J = np.column_stack([(numeric_field(delta, z0 + h * u, law, side)
                              - numeric_field(delta, z0 - h * u, law, side)) / (2 * h)
                             for u in np.eye(2)])
        ev = np.sort(np.linalg.eigvals(J).real)
        rates = st.growth_rates(delta, z0, law=law, side=side)
        assert len(rates) == 2
        got = sorted(q["eigenvalue"] for q in rates)
        np.testing.assert_allclose(got, ev, rtol=1e-5, atol=1e-7)
        for q in rates:
            assert q["measured_rate"] == pytest.approx(q["eigenvalue"], rel=0.02)
            assert q["stays_on_eigenvector"] > 0.999


def test_equilibrium_study_and_rest_at():
    row = st.equilibrium_study(60.0, duration_s=20.0)
    (e,) = row["spurious"]
    assert e["r_hat"] == pytest.approx(row["closed_form"]["r_hat"], rel=1e-9)
    assert set(row["growth"]) == set(st.LAW_VARIANTS)
    rest = row["simulate_from_spurious_pose"]
    assert rest["max_displacement_m"] < 1e-6 and not rest["converged"]
    assert rest["duration_s"] == pytest.approx(20.0)
    # turned away from the equilibrium the loop moves (so that the check can fail)
    moved = st.rest_at([e["pose"][0], e["pose"][1], 20.0], e["r_hat"], duration_s=20.0)
    assert moved["max_displacement_m"] > 1e-3


@pytest.mark.parametrize("name", ["exp_circular_known", "exp_general_motion"])
def test_pi_gain_overshoots_by_the_heading_tolerance(name):
    """The linearised PI loop theta' = -a theta - b int(theta), integrated with scipy."""
    from scipy.integrate import solve_ivp

    from epiopt.scenario import load_scenario

    sc = load_scenario(name)
    p, c, fu = sc.params, sc.params.control, sc.camera.fu
    lam_i = st.pi_gain(sc)
    if c.radius is not None:  # Eq. (16) on the circle
        a, b = c.lambda_ / (2 * fu), lam_i / (2 * fu)
    else:  # the psi law of Eq. (19)
        a, b = c.lambda_a / fu, lam_i / fu
    theta0 = abs(math.remainder(p.initial.alpha - p.desired.alpha, 2 * math.pi))
    sol = solve_ivp(lambda _t, z: [-a * z[0] - b * z[1], z[0]], (0.0, 40.0 / a),
                    [theta0, 0.0], rtol=1e-10, atol=1e-13, dense_output=True)
    t = np.linspace(0.0, 40.0 / a, 200001)
    undershoot = -np.min(sol.sol(t)[0])
    assert undershoot == pytest.approx(math.radians(p.tol_heading_deg), rel=1e-4)
    assert b < a * a / 4  # overdamped: well below critical damping
