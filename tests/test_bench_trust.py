"""Tests of experiments/bench_trust.py (the estimator's trust benchmark).

The script's ``compute`` runs in quick mode (two configurations per set), its JSON is read
back, and its contents are compared with references computed here: the true epipoles
from the camera frames built by hand (the other camera's centre projected), the errors
from the estimates by the angle of ``(1, fu rho)``, and every rate, median and "within 2
std" fraction of the summary recomputed from the per-configuration records. The target
logic (which targets a run checks, how a miss is reported, the timing flag) is checked
on hand-made numbers, where the answer is known.
"""

from __future__ import annotations

import argparse
import copy
import importlib
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"


@pytest.fixture(scope="module")
def script():
    with pytest.MonkeyPatch.context() as mp:
        mp.syspath_prepend(str(EXPERIMENTS))  # the script imports its sibling _common
        yield importlib.import_module("bench_trust")


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    return tmp_path_factory.mktemp("bench_trust")


@pytest.fixture(scope="module")
def data(script, out):
    """Quick-mode numbers as written to and read back from JSON."""
    args = argparse.Namespace(quick=True, jobs=1, scheduler=None, quiet=True, out=out)
    common = sys.modules["_common"]
    path = common.write_json(out, "data", script.compute(args))
    return json.loads(path.read_text())


def _rho_by_hand(fu, pose, other) -> float:
    """1 / (u_e - u0) of the epipole of ``other``'s centre in ``pose``'s camera."""
    x, y, alpha = pose
    z_axis = np.array([math.cos(math.radians(alpha)), math.sin(math.radians(alpha))])
    x_axis = np.array([math.sin(math.radians(alpha)), -math.cos(math.radians(alpha))])
    b = np.array(other[:2]) - np.array([x, y])
    return float(b @ z_axis) / (fu * float(b @ x_axis))


def _angle_error_by_hand(rho, rho_true, fu) -> float:
    d = math.degrees(math.atan(fu * rho)) - math.degrees(math.atan(fu * rho_true))
    d = abs(d) % 180.0
    return min(d, 180.0 - d)


def test_the_quick_run_passes_its_checks_and_draws_the_figure(script, data, out):
    script.checks(data)
    script.plot(data, out)
    assert (out / "bench_trust.png").is_file()
    assert "| near | uncalibrated |" in (out / "summary.md").read_text()


def test_every_set_has_its_configurations(script, data):
    assert list(data["records"]) == list(script.SETS)
    for name, recs in data["records"].items():
        assert len(recs) == script.N_QUICK
        for r in recs:
            assert len(r["config"]["objects"]) == (3 if name == "three" else 2)
            assert r["fu"] == (250.0 if name == "small" else 400.0)
    parts = [r["part"] for r in data["records"]["circle"]]
    assert parts == ["random", "default"]
    default = data["records"]["circle"][1]["config"]
    assert default["desired"] == pytest.approx([1.0, 0.0, 180.0])
    assert 2.0 <= default["theta_deg"] <= 60.0
    assert data["settings"]["seeds"]["near"] != 777


def test_truth_and_errors_match_a_computation_by_hand(data):
    n_scored = 0
    for recs in data["records"].values():
        for r in recs:
            a, d, fu = r["config"]["actual"], r["config"]["desired"], r["fu"]
            truth = (_rho_by_hand(fu, a, d), _rho_by_hand(fu, d, a))
            assert r["truth_rho"] == pytest.approx(truth, rel=1e-9, abs=1e-15)
            for v in ("uncalibrated", "calibrated"):
                o = r[v]
                if not math.isfinite(o["rho_a"]):
                    continue
                n_scored += 1
                ea = _angle_error_by_hand(o["rho_a"], truth[0], fu)
                ed = _angle_error_by_hand(o["rho_d"], truth[1], fu)
                assert o["err_a"] == pytest.approx(ea, abs=1e-9)
                assert o["err_d"] == pytest.approx(ed, abs=1e-9)
                assert o["err"] == pytest.approx(max(ea, ed), abs=1e-9)
    assert n_scored >= 12


def test_summary_is_recomputed_from_the_records(data):
    for name, recs in data["records"].items():
        for v in ("uncalibrated", "calibrated"):
            m = data["summary"][name][v]
            outs = [r[v] for r in recs]
            conf = [o for o in outs if o["success"]]
            amb = [o for o in outs if not o["success"] and o["ambiguous"]]
            n = len(outs)
            assert m["n"] == n and m["n_confident"] == len(conf)
            assert m["confident_frac"] == pytest.approx(len(conf) / n)
            assert m["ambiguous_frac"] == pytest.approx(len(amb) / n)
            assert m["failed_frac"] == pytest.approx((n - len(conf) - len(amb)) / n)
            wrong = [o for o in conf if not o["err"] <= 5.0]
            assert m["confident_wrong"] == len(wrong)
            assert m["confident_wrong_frac"] == pytest.approx(len(wrong) / n)
            if conf:
                errs = sorted(o["err"] for o in conf)
                mid = len(errs) // 2
                med = errs[mid] if len(errs) % 2 else 0.5 * (errs[mid - 1] + errs[mid])
                assert m["median_deg"] == pytest.approx(med)
                assert m["p95_deg"] <= errs[-1] + 1e-12 and m["p95_deg"] >= med - 1e-12
                for view in ("a", "d"):
                    inside = [o[f"err_{view}"] <= 2.0 * o[f"std_{view}"] for o in conf]
                    assert m[f"within_2std_{view}"] == pytest.approx(sum(inside) / len(conf))
                    assert all(o[f"std_{view}"] > 0 for o in conf)
            else:
                assert math.isnan(m["median_deg"]) and math.isnan(m["within_2std_a"])


def _full(data):
    """The quick data turned into a full run's (every target checked, no timing)."""
    d = copy.deepcopy(data)
    d["quick"], d["check_timing"] = False, False
    for block in d["summary"].values():
        for m in block.values():
            m.update(confident_wrong_frac=0.0, confident_frac=0.95, median_deg=0.01,
                     p95_deg=0.5, within_2std_a=0.95, within_2std_d=0.95, n_confident=150)
    d["timing"].update(warm_median_ms=100.0, cold_median_ms=1000.0)
    return d


def test_targets_are_checked_on_a_full_run_and_misses_say_by_how_much(script, data):
    common = sys.modules["_common"]
    d = _full(data)
    script.checks(d)  # every target met; the (slow) timing is not checked without the flag
    rows = script.evaluate(d)
    assert all(r["met"] for r in rows if r["checked"])
    assert not any(r["checked"] for r in rows if r["set"] is None)
    d["check_timing"] = True
    with pytest.raises(common.SelfCheckError, match="warm_median_ms.*95 above"):
        script.checks(d)
    d = _full(data)
    d["summary"]["mirror"]["calibrated"]["confident_wrong_frac"] = 0.015
    d["summary"]["general"]["uncalibrated"]["median_deg"] = 0.25
    d["summary"]["small"]["uncalibrated"]["within_2std_a"] = 0.99
    with pytest.raises(common.SelfCheckError, match="3 target") as info:
        script.checks(d)
    msg = str(info.value)
    assert "confident_wrong_frac (mirror, calibrated)" in msg and "0.01 above" in msg
    assert "median_deg (general, uncalibrated)" in msg and "0.05 above" in msg
    assert "within_2std_a (small, uncalibrated)" in msg
    # 'small' is not held to the confident rate, and few confident answers are not
    # held to the "within 2 std" range
    d = _full(data)
    d["summary"]["small"]["uncalibrated"]["confident_frac"] = 0.5
    d["summary"]["mirror"]["uncalibrated"].update(n_confident=3, within_2std_a=0.5)
    script.checks(d)
