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
