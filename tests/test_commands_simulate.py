"""`epiopt simulate` (epiopt.commands.simulate): JSON, summary, plot, animation, errors.

References: the run's own convergence tolerance and the scenario's desired heading for
the JSON; the files the command is asked to write (PNG and GIF signatures).
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "epiopt", "simulate", *args],
                          capture_output=True, text=True, timeout=300)


def test_cli_json():
    out = run_cli("--scenario", "fig11_rhat0_2", "--json")
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert d["converged"] and d["position_error_m"] < 1e-4
    assert len(d["final_pose"]) == 3 and d["final_pose"][2] == pytest.approx(120.0, abs=0.01)


def test_cli_summary_and_plot(tmp_path, capsys):
    from epiopt.cli import main

    png = tmp_path / "t.png"
    # 4 s of a 300 s run: not converged, so exit status 1 (issue 12, item 7)
    assert main(["simulate", "--scenario", "exp_circular_known", "--duration", "4",
                 "--plot", str(png)]) == 1
    out = capsys.readouterr().out
    assert "phase switch  t = 0 s" in out and "frames        11 (0 failed)" in out
    assert "converged     no" in out and f"plot          {png}" in out
    assert png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_cli_animation(tmp_path):
    gif = tmp_path / "t.gif"
    out = run_cli("--scenario", "exp_circular_known", "--duration", "4", "--animate", str(gif))
    assert out.returncode == 0, out.stderr
    assert gif.read_bytes()[:3] == b"GIF"


def test_cli_bad_scenario_is_one_line_error(tmp_path, capsys):
    from epiopt.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text('[servo]\ninitial = [0, 0, 0]\ndesired = [1, 0, 0]\nlambda_r = -1.0\n')
    assert main(["simulate", "--scenario", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("epiopt: error:") and "lambda_r" in err
    assert main(["simulate"]) == 2


# ------------------------------------------------------------------ exit status, outputs

AWAY = """
[scenario]
name = "away"
scene = "circular"

[servo]
initial = [0.5, -0.8660254037844386, -60.0]
desired = [1.0, 0.0, 180.0]
radius = 1.0
measurement = "contours"
frame_rate_hz = 2.5
duration_s = 1.0
estimator = { symmetric = true }
tracking = "off"
"""


def test_a_run_whose_every_frame_failed_exits_1(tmp_path):
    """The camera looks away from the only object: no frame measures anything."""
    sc = tmp_path / "away.toml"
    sc.write_text(AWAY)
    out = run_cli("--scenario", str(sc), "--json")
    assert out.returncode == 1, out.stderr
    d = json.loads(out.stdout)
    assert d["frames"] == 3 and d["failed_frames"] == 3 and d["converged"] is False
    assert "Traceback" not in out.stderr


def test_trajectory_needs_json(capsys):
    from epiopt.cli import main

    assert main(["simulate", "--scenario", "fig11_rhat0_2", "--trajectory"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("epiopt: error:") and "--trajectory" in err and "--json" in err


@pytest.fixture
def no_simulation(monkeypatch):
    """Fail the test if the simulation runs: every refusal must come before it."""
    import epiopt.simulation

    def refuse(*args, **kwargs):
        raise AssertionError("the simulation ran before the output was checked")

    monkeypatch.setattr(epiopt.simulation, "simulate", refuse)


def test_output_files_are_checked_before_the_run(tmp_path, capsys, no_simulation):
    from epiopt.cli import main

    precious = tmp_path / "precious.txt"
    precious.write_text("notes")
    existing = tmp_path / "old.png"
    existing.write_bytes(b"mine")
    folder = tmp_path / "adir"
    folder.mkdir()
    cases = [
        ("--plot", str(tmp_path / "nodir" / "x.png"), "does not exist"),
        ("--plot", str(precious), "extension"),
        ("--plot", str(tmp_path / "vnoext"), "no file extension"),
        ("--plot", str(folder), "is a folder"),
        ("--plot", str(existing), "already exists"),
        ("--animate", str(tmp_path / "run.png"), ".gif"),
        ("--animate", str(tmp_path / "nodir" / "run.gif"), "does not exist"),
    ]
    for option, path, what in cases:
        assert main(["simulate", "--scenario", "fig11_rhat0_2", option, path]) == 2, path
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("epiopt: error:"), err
        assert option in err and what in err, (path, err)
    assert precious.read_text() == "notes" and existing.read_bytes() == b"mine"
    assert not (tmp_path / "vnoext.png").exists() and not (tmp_path / "adir.png").exists()
    assert sorted(p.name for p in folder.iterdir()) == []


@pytest.mark.skipif(sys.platform == "win32" or __import__("os").geteuid() == 0,
                    reason="permission bits do not stop root")
def test_plot_into_a_read_only_folder_is_refused_before_the_run(tmp_path, capsys,
                                                                 no_simulation):
    from epiopt.cli import main

    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert main(["simulate", "--scenario", "fig11_rhat0_2", "--plot",
                     str(ro / "x.png")]) == 2
    finally:
        ro.chmod(0o700)
    err = capsys.readouterr().err
    assert "--plot" in err and "cannot write" in err


def test_overwrite_replaces_an_existing_plot(tmp_path):
    png = tmp_path / "run.png"
    png.write_bytes(b"old")
    out = run_cli("--scenario", "fig11_rhat0_2", "--plot", str(png), "--overwrite", "--json")
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["plot"] == str(png)
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_an_unusable_desired_view_and_the_measurement_are_named(tmp_path):
    sc = tmp_path / "nothing.toml"
    sc.write_text(AWAY.replace('desired = [1.0, 0.0, 180.0]', 'desired = [1.0, 0.0, 0.0]')
                  .replace("[servo]", "[servo]\ncheck_visibility = false")
                  .replace('"contours"', '"image"'))
    out = run_cli("--scenario", str(sc))
    assert out.returncode == 2 and out.stderr.count("\n") == 1
    assert "the desired view cannot be used: the image is uniform" in out.stderr
    # a scenario without a scene: the measurement asked for is the one named
    out = run_cli("--scenario", "fig11_rhat0_2", "--measurement", "image")
    assert out.returncode == 2
    assert "the image measurement needs a scene with objects" in out.stderr


def test_servo_values_are_refused_with_one_prefix(tmp_path, capsys):
    from epiopt.cli import main

    for change, expected in (
            (("duration_s = 1.0", "duration_s = -5"),
             "[servo] duration_s must be positive, got -5"),
            (("radius = 1.0", "r_hat0 = -2.0"), "[servo] r_hat0 must be non-negative, got -2")):
        sc = tmp_path / "bad.toml"
        sc.write_text(AWAY.replace(*change))
        assert main(["simulate", "--scenario", str(sc)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and expected in err, err
        assert "ServoParams" not in err and err.count("[servo]") == 1


def test_r_hat0_zero_is_a_shipped_grid_value():
    """r_hat0 = 0 (Fig. 12, the basin map's grid) stays accepted."""
    from epiopt.scenario import load_scenario

    assert load_scenario("fig12_rhat0_0").params.control.r_hat0 == 0.0


def test_robot_and_controller_overrides(capsys):
    """--controller mpc --robot unicycle on the MPC's shipped start converges (its MPC
    frames recorded); the unicycle on a scenario with the holonomic law's keys is refused
    with a one-line error and exit 2."""
    from epiopt.cli import main

    assert main(["simulate", "--scenario", "mpc_visibility", "--controller", "mpc",
                 "--robot", "unicycle", "--measurement", "ideal-sampled", "--duration", "60",
                 "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["converged"]
    assert any(e["kind"] == "mpc_objects" for e in d["events"]), d["events"]
    assert main(["simulate", "--scenario", "exp_general_motion", "--robot", "unicycle"]) == 2
    err = capsys.readouterr().err
    assert "unicycle" in err and len(err.strip().splitlines()) == 1
