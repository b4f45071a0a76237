"""Stability study (epiopt.stability) against closed forms, finite differences and runs.

References: the closed forms of m_a and m_s (README); the spurious equilibrium of
(18)-(19) derived by hand (both epipoles at infinity with the camera turned by pi:
``r_hat = -r tan^2(Delta/2)``, ``psi = Delta + pi``); finite-difference Jacobians of the
control laws evaluated through the numeric geometry.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from epiopt import Camera, EpioptError, PlanarPose
from epiopt import geometry as g
from epiopt import stability as st
from epiopt.control import unknown_radius_pose, unknown_radius_rates
from epiopt.records import StopKind

UNIT = Camera(1.0, 1.0, 0.0, 0.0)


# ---------------------------------------------------------------- relations (12), (17)

def test_relation_maps_match_the_closed_forms_and_the_sign_analysis():
    theta = np.linspace(-3.0, 3.0, 61)
    p = np.array([-2.0, -0.5, 0.3, 0.8, 1.0, 1.25, 3.0])
    maps = st.relation_maps(theta, p, fu=2.0)
    TT, PP = np.meshgrid(theta, p)
    with np.errstate(divide="ignore", invalid="ignore"):
        m_a = (PP - 1 / PP) / (2.0 * np.sin(TT))
        m_s = (PP + 1 / PP - 2 * np.cos(TT)) / (2.0 * np.sin(TT))
    ok = TT != 0
    np.testing.assert_allclose(maps.m_a[ok], m_a[ok], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(maps.m_s[ok], m_s[ok], rtol=1e-9, atol=1e-12)
    pos = (PP > 0) & (PP != 1) & ok
    # printed (12) holds exactly on the half plane sin(theta) < 0 (for p > 0, p != 1)
    np.testing.assert_array_equal(maps.holds["eq12_printed"][pos], np.sin(TT[pos]) < 0)
    # corrected relations hold on the whole p > 0 half plane
    assert maps.holds["eq12_corrected"][pos].all()
    assert maps.holds["eq17_corrected"][(PP > 0) & ok].all()
    assert not maps.holds["eq17_printed"][(PP > 0) & ok].any()


def test_neighbourhood_of_the_goal():
    maps = st.relation_maps()
    nb = maps.neighbourhood
    spacing = 2 * math.pi / 182
    assert nb["eq12_printed"]["radius"] <= 1.01 * spacing  # no neighbourhood at all
    assert nb["eq17_printed"]["radius"] <= 1.01 * spacing
    for key in ("eq12_corrected", "eq17_corrected"):
        assert nb[key]["whole_grid"]
        assert nb[key]["p_range"] == pytest.approx([1 / 3, 3.0])
    json.dumps(maps.to_dict(), allow_nan=False)
    with pytest.raises(EpioptError):
        st.relation_maps(p=[0.0, 1.0])


# ---------------------------------------------------------------- equilibria of (19)

def numeric_field(delta, z, law, side, lambda_r=1.0, lambda_a=0.1):
    phi_i = -delta
    ci, desired = g.circular_pose(phi_i), g.circular_pose(0.0)
    pose = PlanarPose(*unknown_radius_pose(phi_i, (ci.x, ci.y), z[0], z[1]))
    ra, rd = g.inverse_displacements(UNIT, pose, desired)
    return np.array(unknown_radius_rates(ra + rd, ra - rd, lambda_r, lambda_a, law, side))


@pytest.mark.parametrize("delta_deg", [60.0, -60.0, 120.0, -20.0])
def test_equilibria_match_the_hand_derivation(delta_deg):
    delta = math.radians(delta_deg)
    eqs = st.equilibria(delta)
    goal, *others = eqs
    assert goal.kind == "goal" and goal.eigenvalues is None and "no Jacobian" in goal.note
    assert goal.r_hat == 1.0 and goal.psi == pytest.approx(delta)
    (spurious,) = others  # exactly one more, modulo 2 pi
    assert spurious.kind == "spurious" and spurious.facing_away
    assert spurious.r_hat == pytest.approx(-math.tan(delta / 2) ** 2, rel=1e-9)
    assert g.wrap_angle(spurious.psi - delta - math.pi) == pytest.approx(0.0, abs=1e-9)
    assert abs(spurious.m_a) < 1e-9 and abs(spurious.m_s) < 1e-9
    # eigenvalues against a finite-difference Jacobian of the numeric laws
    z0 = np.array([spurious.r_hat, spurious.psi])
    for key, (law, side) in {"side+1": ("side", 1.0), "side-1": ("side", -1.0),
                             "paper": ("paper", 1.0)}.items():
        h = 1e-6
        J = np.column_stack([(numeric_field(delta, z0 + h * e, law, side)
                              - numeric_field(delta, z0 - h * e, law, side)) / (2 * h)
                             for e in np.eye(2)])
        ev = np.sort_complex(np.linalg.eigvals(J))
        ref = np.sort_complex(np.array(spurious.eigenvalues[key]))
        np.testing.assert_allclose(ev, ref, rtol=1e-5, atol=1e-7)
        assert spurious.stable[key] == bool(np.all(ev.real < 0))
    # the psi direction: psi_dot = lambda_a m_s decays there for the corrected laws
    assert any(abs(e.real + 0.1) < 1e-9 for e in spurious.eigenvalues["side+1"])
    json.dumps([e.to_dict() for e in eqs], allow_nan=False)


def test_spurious_equilibrium_is_a_saddle_on_the_start_side():
    """With the sign measured at the start (m_s > 0 for Delta > 0), the facing-away
    equilibrium is unstable; with the printed signs it is a saddle too."""
    (_, spurious) = st.equilibria(math.radians(60.0))
    assert not spurious.stable["side+1"] and spurious.stable["side-1"]
    assert not spurious.stable["paper"]


def test_closed_loop_field_function():
    F = st.closed_loop_field(math.radians(60.0), law="side", side=1.0)
    z = [1.4, 0.3]
    f, J = F(z)
    np.testing.assert_allclose(np.array(f).ravel(), numeric_field(math.radians(60.0), z,
                                                                 "side", 1.0), rtol=1e-10)
    assert np.array(J).shape == (2, 2)
    with pytest.raises(EpioptError):
        st.closed_loop_field(1.0, law="nope")


# ---------------------------------------------------------------- basins

def test_basin_map_small_grid_ideal_and_sampled():
    basin = st.basin_map([-60.0, 60.0], [0.5, 2.0])
    assert basin.converged.shape == (2, 2) and basin.converged.all()
    assert basin.fraction_converged == 1.0
    assert np.all(basin.position_error_m <= 1e-3)
    sampled = st.basin_map([60.0], [2.0], measurement="ideal-sampled", frame_rate_hz=2.5)
    assert sampled.converged.all(), sampled.reasons
    d = json.loads(json.dumps(basin.to_dict(), allow_nan=False))
    assert d["outcome"] == [["converged"] * 2] * 2


def test_basin_map_shows_the_fig13_failure(tmp_path):
    """lambda_a = 1 with lambda_r = 1 and r_hat0 = 3: the camera runs into the singular
    configuration (desired centre on its optical axis); lambda_r = 10 recovers."""
    slow = st.basin_map([60.0], [3.0], lambda_r=1.0, lambda_a=1.0, duration_s=60.0)
    fast = st.basin_map([60.0], [3.0], lambda_r=10.0, lambda_a=1.0, duration_s=60.0)
    assert not slow.converged.any() and slow.outcome[0, 0] == "stopped"
    assert fast.converged.all()
    path = fast.save(tmp_path / "basin.json")
    assert json.loads(path.read_text())["fraction_converged"] == 1.0
    with pytest.raises(EpioptError):
        st.basin_map([], [1.0])


def test_basin_map_on_a_scenario_with_a_scene():
    """The scenario's camera, scene and gains; the start on its circle, either side."""
    basin = st.basin_map([-60.0, 60.0], [2.0], scenario="exp_general_motion",
                         measurement="ideal-sampled", duration_s=240.0,
                         tol_position_m=5e-3, tol_heading_deg=0.5)
    assert basin.outcome.tolist() == [["stopped", "converged"]]
    assert "outside the 320x240 image" in basin.reasons[0, 0]  # the objects leave the view


# ------------------------------------------------------------
# The analysis helpers of epiopt.stability: cell classes, basin summaries, checked equilibria.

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


def numeric_field_r(delta, z, law, side, r=1.0, lambda_r=1.0, lambda_a=0.1):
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
            numeric_field_r(delta, [cf["r_hat"], cf["psi"]], law, side, r=1.5), 0.0,
            atol=1e-12)


def test_growth_rates_are_the_eigenvalues_of_a_finite_difference_jacobian():
    delta = math.radians(60.0)
    cf = st.spurious_closed_form(delta)
    z0 = np.array([cf["r_hat"], cf["psi"]])
    for law, side in st.LAW_VARIANTS.values():
        h = 1e-6
        J = np.column_stack([(numeric_field_r(delta, z0 + h * u, law, side)
                              - numeric_field_r(delta, z0 - h * u, law, side)) / (2 * h)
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
