"""The plotting package (epiopt.plotting): the one place where epiopt meets matplotlib.

Its modules have their own test modules (test_plotting_lines.py, test_plotting_servo.py,
test_plotting_estimate.py). What the package promises is checked here: its modules import
matplotlib only inside the functions that draw, so importing them (and everything below
them in the package) does not import it. Reference: ``sys.modules`` of a fresh
interpreter, where a module that imports matplotlib at the top would leave it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

MODULES = ["epiopt.plotting", "epiopt.plotting.lines", "epiopt.plotting.servo",
           "epiopt.plotting.estimate"]


def test_importing_the_plotting_modules_does_not_import_matplotlib():
    code = ("import importlib, json, sys\n"
            f"for name in {MODULES!r}:\n"
            "    importlib.import_module(name)\n"
            "print(json.dumps(sorted(m for m in sys.modules if m.startswith('matplotlib'))))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout) == []
    # the check can fail: importing pyplot does leave matplotlib in sys.modules
    probe = subprocess.run([sys.executable, "-c", code.replace(
        "print(", "import matplotlib.pyplot\nprint(")], capture_output=True, text=True,
        timeout=120, env={**os.environ, "MPLBACKEND": "Agg"})
    assert probe.returncode == 0, probe.stderr
    assert "matplotlib" in json.loads(probe.stdout)

