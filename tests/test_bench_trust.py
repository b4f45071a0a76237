"""Tests of experiments/bench_trust.py (the script of the trust benchmark, epiopt.trust).

The script's ``compute`` runs in quick mode (two configurations per set), its JSON is read
back, its quick self-check passes and it draws the figure; its full-run self-check (the
key claim and the timing flag) is checked on hand-made numbers, where the answer is
known. The sets, the scores and the targets are tested in test_trust.py.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import pytest
from factories import import_script, trust_full_run

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"


@pytest.fixture(scope="module")
def script():
    return import_script("bench_trust")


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


def test_the_quick_run_passes_its_checks_and_draws_the_figure(script, data, out):
    script.checks(data)
    script.plot(data, out)
    assert (out / "bench_trust.png").is_file()
    assert "| near | uncalibrated |" in (out / "summary.md").read_text()


def test_the_self_check_is_the_key_claim_and_the_timing_flag(script, data):
    """Full-run self-check: no confident wrong answer in near, small and three (both
    variants), the timing targets with --check-timing; other missed targets are reported
    (epiopt.trust.missed_targets, tested in test_trust.py) but do not fail the run."""
    common = sys.modules["_common"]
    d = trust_full_run(data)
    script.checks(d)  # every target met; the (slow) timing is not checked without the flag
    d["check_timing"] = True
    with pytest.raises(common.SelfCheckError, match="warm_median_ms.*95 above"):
        script.checks(d)
    d = trust_full_run(data)
    d["summary"]["mirror"]["calibrated"]["confident_wrong_frac"] = 0.015
    d["summary"]["general"]["uncalibrated"]["median_deg"] = 0.25
    d["summary"]["small"]["uncalibrated"]["within_2std_a"] = 0.99
    d["summary"]["mirror"]["uncalibrated"].update(confident_wrong=3)
    d["summary"]["general"]["calibrated"].update(confident_wrong=1)
    script.checks(d)  # missed targets and wrong answers outside the claim's sets
    for s, v in (("near", "uncalibrated"), ("small", "calibrated"), ("three", "calibrated")):
        d = trust_full_run(data)
        d["summary"][s][v].update(confident_wrong=1, n=200)
        with pytest.raises(common.SelfCheckError,
                           match=f"confident wrong.*{s}, {v}: 1 confident wrong of 200"):
            script.checks(d)
