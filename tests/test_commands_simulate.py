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
    assert main(["simulate", "--scenario", "exp_circular_known", "--duration", "4",
                 "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "phase switch  t = 0 s" in out and "frames        11 (0 failed)" in out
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
