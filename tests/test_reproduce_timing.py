"""Wall-clock targets: measured and reported always, checked only where a script runs alone.

``experiments/_common.check_timing`` fails a script run as its own command (or with
``--check-timing``) and only reports under ``epiopt reproduce`` (``EPIOPT_CHECK_TIMING=0``,
unless ``epiopt reproduce --check-timing``). References: hand-made benchmark numbers
with one wall-clock target missed (the issue's 51.8 ms cold median against 50 ms) and
every scientific target met, and a tiny script in the house style.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from factories import import_script

from epiopt import reproduce as rp
from epiopt.accuracy import ESTIMATION_TARGETS, TARGETS_AT_LEAST
from epiopt.cli import main

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"


@pytest.fixture
def common():
    import_script("bench_estimation")  # imports experiments/_common as _common
    module = sys.modules["_common"]
    saved = dict(module._timing)
    yield module
    module._timing.update(saved)


def _estimation_data(**values) -> dict:
    met = {k: (v * 2 if k in TARGETS_AT_LEAST else v / 2) for k, v in ESTIMATION_TARGETS.items()}
    return {"settings": {"target_method": "nlp"}, "targets": dict(ESTIMATION_TARGETS),
            "values": {**met, **values}, "checked": list(ESTIMATION_TARGETS)}


def test_bench_estimation_reports_a_missed_solve_time_unless_timing_is_checked(common):
    script = import_script("bench_estimation")
    data = _estimation_data(cold_median_ms=51.8)
    common._timing.update(enforce=False, missed=[])
    script.checks(data)  # under epiopt reproduce: reported only
    assert len(common._timing["missed"]) == 1
    assert "cold_median_ms = 51.8 (target <= 50)" in common._timing["missed"][0]
    common._timing.update(enforce=True, missed=[])
    with pytest.raises(common.SelfCheckError, match="cold_median_ms = 51.8.*wall-clock"):
        script.checks(data)
    # A scientific target is checked either way.
    common._timing.update(enforce=False, missed=[])
    with pytest.raises(common.SelfCheckError, match="image_median_deg"):
        script.checks(_estimation_data(cold_median_ms=51.8, image_median_deg=0.4))


def test_bench_servo_reports_a_slow_loop_unless_timing_is_checked(common):
    script = import_script("bench_servo")
    run = {"law": "P", "scenario": "exp_circular_known", "success": True, "failed_frames": 0,
           "converged": True, "position_error_m": 1e-3, "orientation_error_deg": 0.1,
           "reason": "converged"}
    data = {"quick": False, "tolerances": {"position_m": 0.01, "heading_deg": 0.5},
            "costs": {name: {"total": {"n": 10, "median": 25.0}}
                      for name in ("all", *script.EXPERIMENTS)},
            "runs": [dict(run, scenario=name) for name in script.EXPERIMENTS],
            "target_median_ms": 20.0, "machine": {"load_average_before": [2.0, 2.0, 2.0]}}
    common._timing.update(enforce=False, missed=[])
    script.checks(data)
    assert "25.0 ms > 20.0 ms" in common._timing["missed"][0]
    common._timing.update(enforce=True, missed=[])
    with pytest.raises(common.SelfCheckError, match="25.0 ms > 20.0 ms"):
        script.checks(data)


SLOW_SCRIPT = '''\
"""A benchmark whose wall-clock target is missed and whose claim holds."""
from _common import check, check_timing, plt, run, save_figure

FIGURE = {"key": "fig11", "paper": True, "order": 11, "figures": [["fig11", "slow"]]}

def compute(args):
    return {"median_ms": 51.8}

def plot(data, out):
    fig, ax = plt.subplots()
    save_figure(fig, out, "fig11", pdf=False)

def checks(data):
    check(True, "the claim")
    check_timing(data["median_ms"] <= 50, f"median {data['median_ms']} ms > 50 ms")

if __name__ == "__main__":
    run(compute, plot, checks, __doc__)
'''


@pytest.fixture
def slow(tmp_path):
    exp = tmp_path / "exp"
    exp.mkdir()
    shutil.copy(EXPERIMENTS / "_common.py", exp / "_common.py")
    (exp / "fig11_unknown_radius.py").write_text(SLOW_SCRIPT)
    return exp


@pytest.mark.parametrize("flag,env,code", [
    ([], None, 1),  # its own command: checked
    (["--no-check-timing"], None, 0),
    ([], "0", 0),  # as epiopt reproduce runs it
    (["--check-timing"], "0", 1),
])
def test_a_script_checks_timing_as_its_own_command_only(slow, tmp_path, flag, env, code):
    environ = {k: v for k, v in os.environ.items() if k != rp.CHECK_TIMING_ENV}
    if env is not None:
        environ[rp.CHECK_TIMING_ENV] = env
    proc = subprocess.run([sys.executable, str(slow / "fig11_unknown_radius.py"), "--out",
                           str(tmp_path / "o"), *flag], capture_output=True, text=True,
                          timeout=120, env={**environ, "MPLBACKEND": "Agg"})
    assert proc.returncode == code, proc.stderr
    if code:
        assert "self-check failed: median 51.8 ms > 50 ms" in proc.stderr
    else:
        assert "wall-clock target missed (reported, not checked" in proc.stdout
        assert "median 51.8 ms > 50 ms" in proc.stdout


def test_reproduce_reports_wall_clock_targets_and_checks_them_on_request(slow, tmp_path):
    out = tmp_path / "out"
    base = ["reproduce", "--experiments", str(slow), "--out", str(out), "--quiet", "fig11"]
    assert main(base) == 0
    log = (out / "fig11" / rp.LOG_FILE).read_text()
    assert f"{rp.CHECK_TIMING_ENV}=0" in log and "median 51.8 ms > 50 ms" in log
    # --check-timing is part of the cache key: the figure runs again, and fails.
    assert main([*base, "--check-timing"]) == 1
    assert "self-check failed: median 51.8 ms" in (
        out / "fig11.partial" / rp.LOG_FILE).read_text()
    assert main(base) == 0  # still cached without the flag
