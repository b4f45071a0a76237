"""Tests of epiopt.trust (the estimator's trust benchmark: sets, estimators, scoring).

The benchmark runs in quick mode (two configurations per set) through the package alone,
its numbers go through JSON and back, and they are compared with references computed
here: the true epipoles from the camera frames built by hand (the other camera's centre
projected), the errors from the estimates by the angle of ``(1, fu rho)``, and every
rate, median and "within 2 std" fraction of the summary recomputed from the
per-configuration records. The target logic (which targets a run scores, how a miss is
reported, the timing flag) and the key claim are checked on hand-made numbers, where the
answer is known.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from factories import trust_full_run

from epiopt import trust
from epiopt.jsonio import to_jsonable


@pytest.fixture(scope="module")
def data():
    """Quick-mode numbers as the script assembles them, through JSON and back."""
    records = [trust.run_one(item) for item in trust.work_items(True)]
    tim = trust.timing(trust.TRAJ_FRAMES_QUICK, quiet=True)
    d = trust.results(records, tim, quick=True, check_timing=False)
    d["wall_time_s"] = 0.0
    d["evaluation"] = trust.evaluate(d)
    return json.loads(json.dumps(to_jsonable(d, strict=False)))  # as the script writes it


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


def test_every_set_has_its_configurations(data):
    assert list(data["records"]) == list(trust.SETS)
    for name, recs in data["records"].items():
        assert len(recs) == trust.N_QUICK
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


def test_targets_are_scored_on_a_full_run_and_misses_say_by_how_much(data):
    d = trust_full_run(data)
    assert trust.missed_targets(d) == []  # every target met; timing not scored (no flag)
    rows = trust.evaluate(d)
    assert all(r["met"] for r in rows if r["checked"])
    assert not any(r["checked"] for r in rows if r["set"] is None)
    d["check_timing"] = True
    assert any(re.search("warm_median_ms.*95 above", m)
               for m in trust.missed_targets(d, timing_only=True))
    d = trust_full_run(data)
    d["summary"]["mirror"]["calibrated"]["confident_wrong_frac"] = 0.015
    d["summary"]["general"]["uncalibrated"]["median_deg"] = 0.25
    d["summary"]["small"]["uncalibrated"]["within_2std_a"] = 0.99
    missed = trust.missed_targets(d)
    assert len(missed) == 3
    msg = "; ".join(missed)
    assert "confident_wrong_frac (mirror, calibrated)" in msg and "0.01 above" in msg
    assert "median_deg (general, uncalibrated)" in msg and "0.05 above" in msg
    assert "within_2std_a (small, uncalibrated)" in msg
    assert trust.missed_targets(d, timing_only=True) == []
    # 'small' is not held to the confident rate, and few confident answers are not
    # held to the "within 2 std" range
    d = trust_full_run(data)
    d["summary"]["small"]["uncalibrated"]["confident_frac"] = 0.5
    d["summary"]["mirror"]["uncalibrated"].update(n_confident=3, within_2std_a=0.5)
    assert trust.missed_targets(d) == []


@pytest.mark.parametrize("where", [(s, v) for s in trust.SETS for v in trust.VARIANTS])
def test_the_key_claim_is_no_confident_wrong_answer_in_near_small_and_three(data, where):
    d = trust_full_run(data)
    assert trust.claim_violations(d) == []
    s, v = where
    d["summary"][s][v].update(confident_wrong=2, n=200)
    expected = [f"{s}, {v}: 2 confident wrong of 200"] if s in {"near", "small", "three"} else []
    assert trust.claim_violations(d) == expected


def test_the_summary_states_the_claim_and_every_target(data):
    text = trust.summary_table(data)
    assert "| near | uncalibrated |" in text
    assert "in the sets near, small and three, both variants: checked on a full run." in text
    n_rows = sum(1 for line in text.splitlines() if line.startswith("| ")
                 and line.split(" | ")[0][2:] in trust.TARGETS)
    # confident wrong 6 x 2, confident 4 x 2, median 3 + 3, P95 3, within 2 std 2 x 6 x 2,
    # timing 2
    assert n_rows == len(data["evaluation"]) == 12 + 8 + 6 + 3 + 24 + 2
    d = trust_full_run(data)
    d["summary"]["three"]["calibrated"].update(confident_wrong=1, n=200)
    d["summary"]["general"]["uncalibrated"]["median_deg"] = 0.25
    d["evaluation"] = trust.evaluate(d)
    text = trust.summary_table(d)
    assert "both variants: FAILS: three, calibrated: 1 confident wrong of 200." in text
    assert "- MISSED median_deg (general, uncalibrated) = 0.25, target <= 0.2: 0.05 above" in text
