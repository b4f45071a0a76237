"""Tests of experiments/newfig_stability.py (equilibria and basins of Eq. (18)-(19)).

The script's ``compute`` runs in quick mode (without its vision-in-the-loop maps, which
the slow test covers through the command line), its JSON is read back, and its
contents are compared with independent facts:

* the spurious equilibrium derived by hand (module docstring of the script): heading
  0, ``r_hat = -r tan^2(Delta/2)`` at ``(r, -2 r tan(Delta/2))``, where the numeric
  geometry puts both epipoles at infinity;
* its eigenvalues against a finite-difference Jacobian of the numeric laws
  (epiopt.geometry + epiopt.control on floats, no CasADi), and the unstable one against
  a growth rate integrated with scipy;
* basin cells re-simulated one by one with epiopt.simulation.simulate from poses built
  here.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from factories import import_script
from scipy.integrate import solve_ivp

from epiopt import Camera, PlanarPose
from epiopt import geometry as g
from epiopt.control import ControlParams, unknown_radius_pose, unknown_radius_rates
from epiopt.scenario import PAPER_LOOP, Scenario, ServoParams
from epiopt.simulation import simulate

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"
SCRIPT = EXPERIMENTS / "newfig_stability.py"
UNIT = Camera(1.0, 1.0, 0.0, 0.0)


@pytest.fixture(scope="module")
def script():
    return import_script("newfig_stability")


@pytest.fixture(scope="module")
def data(script, tmp_path_factory):
    """Quick-mode numbers without the vision maps, as written to and read from JSON."""
    out = tmp_path_factory.mktemp("stability")
    args = argparse.Namespace(quick=True, jobs=1, scheduler=None, quiet=True, out=out,
                              vision=False)
    common = sys.modules["_common"]
    path = common.write_json(out, "data", script.compute(args))
    return json.loads(path.read_text())


def numeric_field(delta, z, law, side, r=1.0, lambda_r=1.0, lambda_a=0.1):
    """(r_hat_dot, psi_dot) of Eq. (19) at controller state z, floats only."""
    phi_i = -delta
    ci, desired = g.circular_pose(phi_i, r), g.circular_pose(0.0, r)
    pose = PlanarPose(*unknown_radius_pose(phi_i, (ci.x, ci.y), z[0], z[1]))
    ra, rd = g.inverse_displacements(UNIT, pose, desired)
    return np.array(unknown_radius_rates(ra + rd, ra - rd, lambda_r, lambda_a, law, side))


def test_self_checks_hold_on_the_saved_numbers(script, data):
    script.checks(data)
    assert set(data["basins"]) == {"ideal", "paper", "sampled", "tracked"}


def test_spurious_equilibria_match_the_hand_derivation(data):
    r = data["setting"]["r"]
    assert data["equilibria"], "no equilibria in the table"
    for row in data["equilibria"]:
        delta = math.radians(row["delta_deg"])
        (e,) = row["spurious"]
        t = math.tan(delta / 2)
        assert e["r_hat"] == pytest.approx(-r * t * t, rel=1e-9, abs=1e-12)
        x, y, a = e["pose"]
        assert (x, y) == pytest.approx((r, -2.0 * r * t), abs=1e-9)
        assert abs(g.wrap_angle(math.radians(a))) < 1e-9  # facing +X, away from the goal
        # both epipoles at infinity there (numeric geometry, not the root finder)
        rho_a, rho_d = g.inverse_displacements(UNIT, PlanarPose(x, y, math.radians(a)),
                                               g.circular_pose(0.0, r))
        assert abs(rho_a) < 1e-9 and abs(rho_d) < 1e-9
        assert row["goal"]["kind"] == "goal" and row["goal"]["eigenvalues"] is None


def test_eigenvalues_against_finite_differences_and_a_scipy_run(data):
    row = data["equilibria"][0]
    delta = math.radians(row["delta_deg"])
    e = row["spurious"][0]
    z0 = np.array([e["r_hat"], e["psi"]])
    h = 1e-6
    for key, (law, side) in {"side+1": ("side", 1.0), "side-1": ("side", -1.0),
                             "paper": ("paper", 1.0)}.items():
        J = np.column_stack([(numeric_field(delta, z0 + h * u, law, side)
                              - numeric_field(delta, z0 - h * u, law, side)) / (2 * h)
                             for u in np.eye(2)])
        ev, vecs = np.linalg.eig(J)
        saved = np.sort_complex([complex(*v) for v in e["eigenvalues"][key]])
        np.testing.assert_allclose(np.sort_complex(ev), saved, rtol=1e-5,
                                   atol=1e-7)
        # the most unstable mode, integrated forward from 1e-6 along its eigenvector
        k = int(np.argmax(ev.real))
        if ev[k].real > 0:
            v = np.real(vecs[:, k]) / np.linalg.norm(np.real(vecs[:, k]))
            T = 2.0 / ev[k].real
            sol = solve_ivp(lambda _t, z, law=law, side=side: numeric_field(delta, z, law, side),
                            (0.0, T),
                            z0 + 1e-6 * v, rtol=1e-11, atol=1e-15)
            rate = math.log(np.linalg.norm(sol.y[:, -1] - z0) / 1e-6) / T
            assert rate == pytest.approx(ev[k].real, rel=1e-2)


def resimulate(basin: dict, i: int, j: int):
    """Cell (i, j) of a saved basin map, run directly through simulate()."""
    s = basin["settings"]
    r, delta = s["r"], math.radians(basin["angles_deg"][j])
    c = s["control"]
    ctrl = ControlParams(lambda_r=c["lambda_r"], lambda_a=c["lambda_a"], law=c["law"],
                         sign_eps=c["sign_eps"], r_hat0=basin["r_hat0"][i],
                         skip_translation=True)
    params = ServoParams(initial=g.circular_pose(-delta, r), desired=g.circular_pose(0.0, r),
                         control=ctrl, measurement=s["measurement"],
                         frame_rate_hz=s["frame_rate_hz"], duration_s=s["duration_s"],
                         output_rate_hz=s["output_rate_hz"],
                         tol_position_m=s["tol_position_m"],
                         tol_heading_deg=s["tol_heading_deg"],
                         max_distance_m=s["max_distance_m"], stop_on_converged=True)
    # the map's loop: its tracking, no velocity limit and no leash (PAPER_LOOP)
    return simulate(Scenario(params, Camera(s["fu"], s["fu"], 0.0, 0.0)),
                    **dict(PAPER_LOOP, tracking=s.get("tracking", "off")))


@pytest.mark.parametrize("key", ["ideal", "paper", "sampled", "tracked"])
def test_cells_agree_with_direct_simulation(data, key):
    basin = data["basins"][key]
    conv = np.array(basin["converged"], dtype=bool)
    # a converged cell and a failed one where the map has both, else the first cell
    picks = {tuple(np.argwhere(conv)[0])} if conv.any() else set()
    if (~conv).any():
        picks.add(tuple(np.argwhere(~conv)[-1]))
    for i, j in picks:
        res = resimulate(basin, int(i), int(j))
        assert res.converged == basin["converged"][i][j]
        outcome = "converged" if res.converged else (
            "stopped" if not res.success else "not converged")
        assert outcome == basin["outcome"][i][j]
        assert res.position_error_m == pytest.approx(basin["position_error_m"][i][j],
                                                     rel=1e-6, abs=1e-9)
        assert res.reason == basin["reasons"][i][j]


def test_cell_classes_are_consistent_with_the_outcomes(script, data):
    for basin in data["basins"].values():
        classes = np.array(basin["summary"]["classes"])
        conv = np.array(basin["converged"], dtype=bool)
        np.testing.assert_array_equal(classes == "converged", conv)
        assert sum(basin["summary"]["counts"].values()) == conv.size
        assert set(classes.ravel()) <= set(script.CLASSES)
    # the printed signs converge nowhere; the package's law everywhere on the quick grid
    assert not np.array(data["basins"]["paper"]["converged"]).any()
    assert np.array(data["basins"]["ideal"]["converged"]).all()


def test_classify_reads_the_simulator_reasons(script):
    c = script.classify
    K = script.StopKind
    assert c("converged", K.COMPLETED, 0.01, 0.1) == "converged"
    assert c("not converged", K.COMPLETED, 1e-6, 0.1) == \
        "translation_left"
    assert c("not converged", K.COMPLETED, 180.0, 0.1) == \
        "facing_away"
    assert c("not converged", K.STALLED, 20.0, 0.1) == "stalled"
    assert c("stopped", K.DIVERGED, 3.0, 0.1) == \
        "diverged"
    assert c("stopped", K.NOT_VISIBLE,
             30.0, 0.1) == "not_visible"
    assert c("stopped", K.FAILED_FRAMES, 3.0, 0.1) == "measurement"


@pytest.mark.slow
def test_script_quick_mode_from_the_command_line(tmp_path):
    proc = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--quiet", "--out",
                           str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "self-checks passed" in proc.stdout
    for name in ("data.json", "stability.png", "equilibria.png", "stability_times.png"):
        assert (tmp_path / name).is_file()
    data = json.loads((tmp_path / "data.json").read_text())
    assert {"vision", "vision_exact"} <= set(data["basins"])
    assert data["basins"]["vision"]["converged"] == [[True]]  # Delta 60 deg, r_hat0 2 r
