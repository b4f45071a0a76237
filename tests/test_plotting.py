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



# ---------------------------------------------------------------- the figure scripts' drawings
# Drawn from the committed numbers (figures/<key>/data.json); the figures are captured
# where the scripts would save them. Reference: what each figure is asked to show.

def _drawn(script: str, key: str, tmp_path, monkeypatch) -> dict:
    """{name: matplotlib Figure} that ``script.plot`` draws from the committed data."""
    from pathlib import Path

    import pytest
    from factories import import_script

    data_file = Path(__file__).resolve().parents[1] / "figures" / key / "data.json"
    if not data_file.is_file():
        pytest.skip(f"no committed data for {key}")
    module = import_script(script)
    figures = {}
    monkeypatch.setattr(module, "save_figure",
                        lambda fig, out, name, **kw: figures.setdefault(name, fig))
    module.plot(json.loads(data_file.read_text()), tmp_path)
    return figures


def test_fig06_views_have_pixel_axis_labels(tmp_path, monkeypatch):
    fig = _drawn("fig06_epipolar_tangents", "fig06", tmp_path, monkeypatch)["fig06"]
    for ax in fig.axes:
        assert (ax.get_xlabel(), ax.get_ylabel()) == ("u (px)", "v (px)")


def test_robustness_counts_its_runs_in_the_right_number(tmp_path, monkeypatch):
    fig = _drawn("newfig_robustness", "robustness", tmp_path, monkeypatch)["robustness"]
    counts = [t.get_text().split("\n")[1] for ax in fig.axes for t in ax.texts
              if "\n" in t.get_text() and t.get_text().split("\n")[0].endswith("%")]
    assert counts, "no cell labels"
    for c in counts:
        n, word = c.split()
        assert word == ("run" if n == "1" else "runs"), c


def test_bench_servo_legend_does_not_cover_the_bars_or_markers(tmp_path, monkeypatch):
    fig = _drawn("bench_servo", "bench_servo", tmp_path, monkeypatch)["bench_servo"]
    ax = fig.axes[0]
    fig.canvas.draw()
    legend = ax.get_legend().get_window_extent()
    marks = [p.get_window_extent() for p in ax.patches]  # the stacked bars
    marks += [ax.transData.transform(xy) for ln in ax.lines for xy in ln.get_xydata()
              if ln.get_linestyle() in ("None", "none", "") and ln.get_marker() == "_"]
    target = ax.transData.transform((0.0, data_target(fig)))[1]
    assert not legend.y0 <= target <= legend.y1, "the legend covers the target line"
    for m in marks:
        if hasattr(m, "overlaps"):
            assert not legend.overlaps(m), "the legend covers a bar"
        else:
            assert not legend.contains(*m), "the legend covers a median marker"


def data_target(fig) -> float:
    """The y of the dotted target line of the bar chart (data units)."""
    (line,) = [ln for ln in fig.axes[0].lines if ln.get_linestyle() == ":"]
    return float(line.get_ydata()[0])


def test_realphotos_pixel_axes_are_labelled(tmp_path, monkeypatch):
    import pytest

    from epiopt.datasets import find_middlebury_ring
    from epiopt.errors import EpioptError

    try:
        find_middlebury_ring()
    except EpioptError:
        pytest.skip("the photographs are not available (EPIOPT_MIDDLEBURY or ../shared/data)")
    figs = _drawn("realphotos", "realphotos", tmp_path, monkeypatch)
    axes = figs["realphotos_pair"].axes
    assert [ax.get_xlabel() for ax in axes] == ["u (px)", "u (px)"]
    assert axes[0].get_ylabel() == "v (px)"
